"""Figures from a sweep: ``python -m tamp_ocp.report SWEEP_DIR --by KEY --out PREFIX``.

``SWEEP_DIR`` is a Hydra multirun folder (``python run.py -m ...``): one job folder per run, each with its composed
config (``.hydra/config.yaml``) and a ``progress.json`` (``python -m tamp_ocp.bench progress`` over the job's
snapshots and final checkpoint: the policy alone on held-out problems at points of training). The jobs are grouped by
the config key ``KEY`` (e.g. ``part2.name``, ``feedback.name``); each group's success is averaged over its jobs (the
seeds) at each point of training, with the standard deviation across them, as the report's figures show.

Writes ``PREFIX.png`` and ``PREFIX.svg`` (success against training minutes, one line per group, ±1 std shaded),
``PREFIX.json`` (the points) and ``PREFIX.md`` (a table of the final points)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tamp_ocp.io import atomic_write_bytes, write_json

PROGRESS = "progress.json"


def sweep_jobs(sweep_dir: str | Path, key: str) -> list[dict]:
    """Every job of ``sweep_dir`` with a ``progress.json``: its folder, ``group`` (the value of ``key`` in its
    config), ``seed`` and ``points`` [(minutes of training, success)], in training order."""
    from omegaconf import OmegaConf

    jobs = []
    for config in sorted(Path(sweep_dir).glob("*/.hydra/config.yaml")):
        job = config.parent.parent
        if not (job / PROGRESS).is_file():
            continue
        cfg = OmegaConf.load(config)
        group = OmegaConf.select(cfg, key)
        if group is None:
            raise SystemExit(f"error: {config} has no key {key}: pass --by with a key of the jobs' configs, e.g. part2.name")
        points = json.loads((job / PROGRESS).read_text())["points"]
        pts = sorted((float(p.get("elapsed_s") or 0.0) / 60.0, float(p["success"])) for p in points)
        jobs.append({"dir": str(job), "group": str(group), "seed": OmegaConf.select(cfg, "seed"), "points": pts})
    return jobs


def group_curves(jobs: list[dict]) -> dict[str, dict]:
    """Per group: at each point of training (the k-th snapshot of every job of the group, as many as the shortest
    job has) the mean minutes, the mean success and its standard deviation across the jobs, and the job count."""
    curves = {}
    for group in sorted({j["group"] for j in jobs}):
        members = [np.array(j["points"]) for j in jobs if j["group"] == group]
        k = min(len(m) for m in members)
        stack = np.stack([m[:k] for m in members])  # (jobs, k, 2)
        curves[group] = {"minutes": stack[:, :, 0].mean(0).tolist(), "success": stack[:, :, 1].mean(0).tolist(),
                         "std": stack[:, :, 1].std(0).tolist(), "jobs": len(members)}
    return curves


def plot(curves: dict[str, dict], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for group, c in curves.items():
        m, s, e = (np.array(c[k]) for k in ("minutes", "success", "std"))
        ax.plot(m, 100 * s, marker="o", label=f"{group} ({c['jobs']} run{'s' if c['jobs'] > 1 else ''})")
        ax.fill_between(m, 100 * (s - e), 100 * (s + e), alpha=0.2)
    ax.set_xlabel("training time (minutes)")
    ax.set_ylabel("policy alone: success (%)")
    ax.set_ylim(-2, 102)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    for suffix in (".png", ".svg"):
        fig.savefig(out.with_suffix(suffix))
    plt.close(fig)


def table(curves: dict[str, dict], key: str) -> str:
    lines = [f"| {key} | runs | minutes | success (mean ± std) |", "|---|---|---|---|"]
    for group, c in curves.items():
        lines.append(f"| {group} | {c['jobs']} | {c['minutes'][-1]:.1f} | {100 * c['success'][-1]:.1f} ± {100 * c['std'][-1]:.1f} % |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tamp_ocp.report", description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--by", required=True, help="the config key that tells the variants apart, e.g. part2.name")
    ap.add_argument("--out", required=True, help="output prefix: PREFIX.png, .svg, .json, .md")
    ap.add_argument("--title", default=None)
    args = ap.parse_args(argv)
    jobs = sweep_jobs(args.sweep_dir, args.by)
    if not jobs:
        raise SystemExit(f"error: no job of {args.sweep_dir} has a {PROGRESS}: run `python -m tamp_ocp.bench progress --checkpoints "
                         f"JOB/snapshots/*.pt JOB/checkpoint.pt --out JOB/{PROGRESS}` for each job first")
    curves = group_curves(jobs)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    plot(curves, out, args.title or f"{Path(args.sweep_dir).name}: by {args.by}")
    write_json(out.with_suffix(".json"), {"sweep": str(args.sweep_dir), "by": args.by, "jobs": jobs, "curves": curves})
    atomic_write_bytes(out.with_suffix(".md"), table(curves, args.by).encode())
    print(table(curves, args.by) + f"wrote {out}.png, .svg, .json, .md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
