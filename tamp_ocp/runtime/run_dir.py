"""The run directory's check before a run starts: it can be created and written, and its disk has room for the
checkpoints and datasets (a run that could not write them would train for nothing)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from tamp_ocp.errors import RunDirError

MIN_FREE_BYTES = 100 * 2**20  # a checkpoint and the datasets of a long robosuite run take tens of MiB


def check_run_dir(path: str | os.PathLike, min_free_bytes: int = MIN_FREE_BYTES) -> Path:
    """Create ``path`` if needed, write and delete a probe file in it and require ``min_free_bytes`` free on its
    disk; :class:`RunDirError` naming the directory and the cause otherwise."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise RunDirError(f"the run directory {path} cannot be written: {e.strerror or e}"
                          + (f" ({e.filename})" if e.filename and str(e.filename) != str(path) else "")) from None
    free = shutil.disk_usage(path).free
    if free < min_free_bytes:
        raise RunDirError(f"the run directory {path} has {free / 2**20:.0f} MiB free on its disk; a run needs at least "
                          f"{min_free_bytes / 2**20:.0f} MiB for its checkpoints and datasets")
    return path
