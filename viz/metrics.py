"""A training run directory in the viewer: its ``metrics.csv`` (``tamp_ocp.runtime.metrics.MetricsLog``) as plots that
refresh while the run writes it. Against training time (minutes): the structured rollouts' success so far, the
dataset sizes (D_task, D_motion, D_neg) and the refinement time per supervised step. The run's evaluations
(``eval/eval.json`` and other ``eval*.json`` below it) are listed beside them, and the newest policy rollout the run
saved (``rollouts/latest``, written at each checkpoint; ``rollouts/live`` under ``part2=online``) plays in the scene.

``python -m viz RUN`` opens it; a ``metrics.csv`` is what makes a folder a run directory."""

from __future__ import annotations

import csv
import json
import threading
import time
from pathlib import Path

import numpy as np

from viz.recording import RecordingError

METRICS = "metrics.csv"
PLOTS = {  # title: columns (a ratio is "numerator/denominator")
    "structured rollouts that succeeded (fraction so far)": ("rollout_successes/rollouts",),
    "dataset rows": ("D_task", "D_motion", "D_neg"),
    "refinement time per supervised step (s)": ("refine_s_per_step",),
}
COLOURS = ("#1f77b4", "#2ca02c", "#d62728")


def read_metrics(run_dir: Path) -> dict[str, np.ndarray]:
    """Every column of ``run_dir/metrics.csv`` as floats, plus ``minutes`` (elapsed_s / 60). A row cut short by a
    run killed mid-write is dropped."""
    path = Path(run_dir) / METRICS
    if not path.is_file():
        raise RecordingError(f"{run_dir}: no {METRICS}; a training run directory (`python run.py mode=train hydra.run.dir=DIR`) holds one")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    columns = list(rows[0]) if rows else []
    whole = [r for r in rows if all(r.get(c) not in (None, "") for c in columns)]
    out = {c: np.array([float(r[c]) for r in whole]) for c in columns}
    out["minutes"] = out.get("elapsed_s", np.zeros(len(whole))) / 60.0
    return out


def series(metrics: dict[str, np.ndarray], column: str) -> np.ndarray:
    """A column, or a ratio "a/b" of two (NaN where b is 0); zeros where the run does not write it."""
    n = len(metrics["minutes"])
    if "/" in column:
        a, b = (metrics.get(c, np.zeros(n)) for c in column.split("/"))
        return np.divide(a, b, out=np.full(n, np.nan), where=b > 0)
    return metrics.get(column, np.zeros(n))


def evaluations(run_dir: Path) -> list[tuple[str, dict]]:
    found = []
    for path in sorted(Path(run_dir).rglob("eval*.json")):
        try:
            found.append((str(path.relative_to(run_dir)), json.loads(path.read_text())))
        except ValueError:
            continue  # being written
    return found


class RunView:
    """The plots of one run directory in ``server``'s GUI, refreshed every ``refresh_s`` seconds."""

    def __init__(self, server, run_dir: str | Path, refresh_s: float = 5.0):
        from viser import uplot

        self.server, self.run_dir, self.refresh_s = server, Path(run_dir), refresh_s
        metrics = read_metrics(self.run_dir)
        self.title = server.gui.add_markdown("")
        self.charts = {}
        for title, columns in PLOTS.items():
            data = (metrics["minutes"], *(series(metrics, c) for c in columns))
            self.charts[title] = server.gui.add_uplot(
                data, (uplot.Series(label="minutes"), *(uplot.Series(label=c, stroke=k, width=2) for c, k in zip(columns, COLOURS))),
                title=title, aspect=1.6, scales={"x": uplot.Scale(time=False)}, axes=(uplot.Axis(label="minutes"), uplot.Axis(size=64)))
        self.evals = server.gui.add_markdown("")
        self.latest = LatestRollout(server, self.run_dir)
        self.refresh()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def refresh(self) -> None:
        """Read metrics.csv and the evaluations again and redraw."""
        metrics = read_metrics(self.run_dir)
        n = len(metrics["minutes"])
        last = {c: metrics[c][-1] for c in ("plans_done", "D_motion") if c in metrics and n}
        self.title.content = (f"**{self.run_dir}**: {n} rows, {metrics['minutes'][-1] if n else 0:.1f} min; "
                              + ", ".join(f"{k} {int(v)}" for k, v in last.items()))
        for title, columns in PLOTS.items():
            self.charts[title].data = (metrics["minutes"], *(series(metrics, c) for c in columns))
        lines = [f"- `{name}`: success {e.get('success_rate', float('nan')):.1%} of {e.get('problems')} problems"
                 for name, e in evaluations(self.run_dir) if "success_rate" in e]
        self.evals.content = "**evaluations**\n\n" + ("\n".join(lines) if lines else "none yet")
        self.latest.refresh()

    def _loop(self) -> None:
        while not self._stop.wait(self.refresh_s):
            try:
                self.refresh()
            except (OSError, RecordingError):
                continue  # the file is being replaced: next time

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.latest.close()


class LatestRollout:
    """The newest rollout file under ``run_dir/rollouts`` (``latest/`` or ``live/``) drawn in ``server``'s scene and
    played in a loop; :meth:`refresh` switches to a newer one when the run has written it."""

    def __init__(self, server, run_dir: Path):
        self.server, self.run_dir = server, Path(run_dir)
        self.text = server.gui.add_markdown("**latest policy rollout**: none yet")
        self.path, self.rec, self.scene, self.domain, self.sim = None, None, None, None, None
        self._lock, self._stop = threading.Lock(), threading.Event()
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

    def newest(self) -> Path | None:
        files = [f for sub in ("latest", "live") for f in (self.run_dir / "rollouts" / sub).glob("rollout_*.npz")]
        return max(files, key=lambda f: f.stat().st_mtime, default=None)

    def refresh(self) -> None:
        from viz.labelling import load_rollout, rollout_domain
        from viz.scenes import make_scene

        path = self.newest()
        if path is None or path == self.path:
            return
        if self.domain is None:
            self.domain = rollout_domain(path)
            self.sim = self.domain.make_sim()
        rec = load_rollout(path, self.domain, self.sim)[0]
        with self._lock:
            self.path, self.rec = path, rec
            if self.scene is None or self.domain.name == "pick2d":  # pick2d colours each problem's targets
                self.server.scene.reset()
                self.scene = make_scene(self.server, rec)
            self.scene.rec = rec
        self.text.content = (f"**latest policy rollout**: `{path.relative_to(self.run_dir)}`, {'succeeded' if rec.success else 'failed'}, "
                             f"{rec.n_steps - 1} steps")

    def _play(self) -> None:
        k = 0
        while not self._stop.is_set():
            with self._lock:
                if self.rec is not None:
                    self.scene.pose(k % self.rec.n_steps)
            k += 1
            time.sleep(self.rec.dt if self.rec is not None else 0.5)

    def close(self) -> None:
        self._stop.set()
        self._player.join(timeout=2.0)
        if self.sim is not None and hasattr(self.sim, "close"):
            self.sim.close()
