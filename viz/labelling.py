"""The labelling interface of the report's §2.3.3, offline: a person watches saved policy rollouts in segments and marks
where a mistake is coming.

A rollout is a ``rollout_<seed>.npz`` that ``run.py mode=eval eval.record=K`` writes
(:func:`tamp_ocp.runtime.evaluation.save_rollout`). Each is shown as a looping segment of ``SEGMENT`` = 12 policy
steps. The keys, each also a button:

- → / ←: shift the segment by ``SHIFT`` = 6 steps. Shifting it off either end loads the next rollout.
- space: "a mistake happens inside this segment". The segment's first step t is recorded as (x_t, during), and up
  to ``PRECEDING`` = 5 earlier steps t − 6, t − 12, … as (x_{t_i}, after), as the report does. The next rollout loads.
- u: uncertain. The line records that, and the next rollout loads.
- q: quit.

Labels are appended to a JSON-lines file, one line per recorded state, flushed and fsynced at once, so a quit or a
crash loses nothing already marked. Each line holds what rebuilds the problem exactly: the domain's flat
``configuration`` and ``goal``, for ``domain.problem_from_configuration``."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np

from tamp_ocp.workers.labels import SHIFT, LabelFile, mark_rows
from viz.recording import Recording, RecordingError

SEGMENT = 12  # policy steps shown at once


def rollout_files(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    files = sorted(folder.glob("rollout_*.npz"))
    if not files:
        raise RecordingError(f"{folder}: no rollout_*.npz; `python run.py mode=eval checkpoint=RUN eval.record=20 "
                             f"hydra.run.dir=DIR` saves 20 in DIR/rollouts")
    return files


def read_rollout(path: Path) -> tuple[np.ndarray, np.ndarray, bool, dict]:
    """(configurations (T + 1, C), goal (n,), success, meta) of a saved rollout, or a named :class:`RecordingError`."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return z["configurations"], z["goal"], bool(z["success"]), json.loads(str(z["meta"]))
    except (OSError, ValueError, KeyError) as e:
        raise RecordingError(f"{path}: not a saved rollout ({e}); save rollouts with `run.py mode=eval eval.record=K`") from e


def rollout_domain(path: Path):
    """The domain of a saved rollout, from its ``meta`` (domain name, objects)."""
    from tamp_ocp.domains import make_domain

    meta = read_rollout(path)[3]
    if meta.get("domain") == "robosuite":
        return make_domain("robosuite", objects=meta["objects"])
    return make_domain(str(meta.get("domain")), n_objects=int(meta["n_objects"]))


def load_rollout(path: Path, domain, sim) -> tuple[Recording, np.ndarray, np.ndarray]:
    """(a Recording to draw, configurations (T + 1, C), goal (n,)) of one saved rollout. Each step's robot
    configuration and scene pose are read back from the simulator, reset to that step's configuration."""
    configurations, goal, success, meta = read_rollout(path)
    if meta.get("domain") != domain.name or int(meta.get("n_objects", -1)) != domain.n_objects:
        raise RecordingError(f"{path}: a {meta.get('domain')} rollout with {meta.get('n_objects')} objects, not {domain.name} with "
                             f"{domain.n_objects}; label one folder of rollouts at a time")
    robot, scene = [], []
    for c in configurations:
        state = domain.reset(sim, domain.problem_from_configuration(c, goal))
        robot.append(state.robot.copy())
        scene.append(domain.scene_pose(state))
    n = len(configurations)
    summary = {}
    if domain.name == "pick2d":
        summary["target_positions"] = np.asarray(state.targets[state.goal]).tolist()
    rec = Recording(path.parent, domain.name, domain.n_objects, meta.get("objects") or None, int(meta.get("seed") or 0), success, [], [],
                    np.array(robot), np.array(scene), np.full(n, -1), np.zeros((0, 1, len(robot[0]))), np.zeros((0, 1, len(robot[0]))),
                    np.zeros((0, 0, 1, len(robot[0]))), np.zeros((0, 0, 3)), float(domain.control_dt), summary)
    return rec, configurations, goal


class Labeller:
    """The labelling server over the rollouts in ``folder``, appending to ``labels``. ``press(key)`` is what each key
    and button does ('right', 'left', 'space', 'u', 'q'); ``done`` is set after q or the last rollout."""

    def __init__(self, folder: str | Path, labels: str | Path, host: str = "127.0.0.1", port: int = 8080):
        import viser

        from viz.app import check_port
        from viz.scenes import make_scene

        self.files = rollout_files(folder)
        self.labels = LabelFile(labels)  # a damaged file: a named error before anything is served
        check_port(host, port)
        self.domain = rollout_domain(self.files[0])
        self.sim = self.domain.make_sim()
        self.server = viser.ViserServer(host=host, port=port, label="tamp_ocp · labelling", verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self._make_scene = make_scene
        self.done = threading.Event()
        self._lock = threading.Lock()
        gui = self.server.gui
        self.status = gui.add_markdown("")
        for label, key, hotkey in (("← earlier", "left", "arrowleft"), ("later →", "right", "arrowright"),
                                   ("mistake in this segment (space)", "space", "space"), ("uncertain (u)", "u", "u"), ("quit (q)", "q", "q")):
            gui.add_button(label).on_click(lambda _, k=key: self.press(k))
            gui.add_command(label, hotkey=hotkey).on_trigger(lambda _, k=key: self.press(k))
        self.index, self.start, self.scene = -1, 0, None
        self._next_rollout()
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

    # -- keys --------------------------------------------------------------------------------------------
    def press(self, key: str) -> None:
        with self._lock:
            if self.done.is_set():
                return
            if key in ("right", "left"):
                self.start += SHIFT if key == "right" else -SHIFT
                if self.start < 0 or self.start + SEGMENT > len(self.configurations):
                    self._next_rollout()  # off either end: a new rollout, as the report's interface did
                else:
                    self._show_status()
            elif key == "space":
                self.labels.append([self._row(t, label) for t, label in mark_rows(self.start)])
                self._next_rollout()
            elif key == "u":
                self.labels.append([self._row(self.start, "uncertain")])
                self._next_rollout()
            elif key == "q":
                self._finish("quit")
            else:
                raise ValueError(f"unknown key {key!r}")

    def _row(self, t: int, label: str) -> dict:
        return {"domain": self.domain.name, "n_objects": self.domain.n_objects, "seed": self.rec.seed, "rollout": self.files[self.index].name,
                "t": int(t), "marked_t": int(self.start), "label": label, "configuration": self.configurations[t].tolist(),
                "goal": np.asarray(self.goal).tolist()}

    # -- display -----------------------------------------------------------------------------------------
    def _next_rollout(self) -> None:
        self.index += 1
        if self.index >= len(self.files):
            self._finish("every rollout seen")
            return
        self.rec, self.configurations, self.goal = load_rollout(self.files[self.index], self.domain, self.sim)
        self.start = 0
        if self.scene is None or self.domain.name == "pick2d":  # pick2d colours each problem's targets; robosuite's scene stays
            self.server.scene.reset()
            self.scene = self._make_scene(self.server, self.rec)
        self.scene.rec = self.rec
        self.scene.pose(0)
        self._show_status()

    def _show_status(self) -> None:
        end = min(self.start + SEGMENT, len(self.configurations)) - 1
        self.status.content = (f"**rollout {self.index + 1} of {len(self.files)}** ({self.files[self.index].name}, "
                               f"{'succeeded' if self.rec.success else 'failed'}): steps {self.start}–{end} of "
                               f"{len(self.configurations) - 1}. {self.labels.lines} lines in {self.labels.path.name}")

    def _finish(self, why: str) -> None:
        self.status.content = f"**done** ({why}): {self.labels.lines} lines in {self.labels.path}"
        self.done.set()

    def _play(self) -> None:
        k = 0
        while not self.done.is_set():
            with self._lock:
                if not self.done.is_set():
                    steps = range(self.start, min(self.start + SEGMENT, len(self.configurations)))
                    self.scene.pose(steps[k % len(steps)])
            k += 1
            time.sleep(self.rec.dt)

    def close(self) -> None:
        self.done.set()
        self._player.join(timeout=2.0)
        self.server.stop()
        if hasattr(self.sim, "close"):
            self.sim.close()
