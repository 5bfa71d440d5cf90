"""The processes of a run and what each holds, read from Linux's ``/proc`` (no psutil in the pinned set).

A local Ray run is one process tree: the driver (``run.py``) starts the GCS server and the raylet, the raylet starts
one worker process per actor. :func:`process_tree` lists a root and every descendant; :func:`sample_process` reads
one process's resident memory (MiB), open file descriptors and name, where Ray's actors are named by their class
(``ray::_PlannerActor``; the method a worker is running, ``.run_for``, is dropped so a process keeps one name).
"""

from __future__ import annotations

import os
from pathlib import Path

PROC = Path("/proc")


def _ppid(pid: int) -> int | None:
    try:
        stat = (PROC / str(pid) / "stat").read_text()
    except OSError:  # gone between the listing and the read
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])  # the name in parentheses may hold spaces


def process_tree(root: int) -> list[int]:
    """``root`` and every live descendant, root first."""
    children: dict[int, list[int]] = {}
    for entry in PROC.iterdir():
        if entry.name.isdigit():
            parent = _ppid(int(entry.name))
            if parent is not None:
                children.setdefault(parent, []).append(int(entry.name))
    tree, todo = [], [root]
    while todo:
        pid = todo.pop()
        tree.append(pid)
        todo.extend(children.get(pid, []))
    return tree


def process_name(cmdline: list[str]) -> str:
    """``ray::_PlannerActor.run_for`` → ``ray::_PlannerActor``; ``/x/bin/python run.py …`` → ``run.py``; a binary → its name."""
    if not cmdline:
        return "?"
    first = cmdline[0]
    if first.startswith("ray::"):
        return first.split()[0].split(".")[0]
    base = os.path.basename(first)
    if base.startswith("python") and len(cmdline) > 1:
        script = next((a for a in cmdline[1:] if not a.startswith("-")), "")
        return "python -m " + cmdline[cmdline.index("-m") + 1] if "-m" in cmdline[1:-1] else os.path.basename(script)
    return base


def sample_process(pid: int) -> dict | None:
    """``{"pid", "name", "rss_mib", "fds"}``, or None for a process that has ended."""
    d = PROC / str(pid)
    try:
        cmdline = [a for a in (d / "cmdline").read_bytes().decode(errors="replace").split("\0") if a]
        rss_kib = next(int(line.split()[1]) for line in (d / "status").read_text().splitlines() if line.startswith("VmRSS:"))
        fds = len(os.listdir(d / "fd"))
    except (OSError, StopIteration):  # ended, or a zombie (no VmRSS)
        return None
    return {"pid": pid, "name": process_name(cmdline), "rss_mib": rss_kib / 1024, "fds": fds}
