"""The labelling interface of the report's §2.3.3: a person watches policy rollouts in segments and marks where a mistake
is coming.

A rollout is a ``rollout_*.npz`` (:func:`tamp_ocp.workers.labels.write_rollout_file`). Offline, they are the episodes
``run.py mode=eval eval.record=K`` saved. Online (``follow``: ``python -m viz --label RUN`` on a run training with
``part2=online``), they are the run's structured rollouts as it writes them to ``RUN/rollouts/live`` (Q_roll), the
newest first, and the labels go to ``RUN/labels.jsonl``, which the run reads as Q_label. Each is shown as a looping
segment of ``SEGMENT`` = 12 policy steps. The keys, each also a button:

- → / ←: shift the segment by ``SHIFT`` = 6 steps. Shifting it off either end loads the next rollout. viser's own
  camera controls turn the view with the same keys; the labeller puts the camera back.
- space: "a mistake happens inside this segment". The segment's first step t is recorded as (x_t, during), and up
  to ``PRECEDING`` = 5 earlier steps t − 6, t − 12, … as (x_{t_i}, after), as the report does. The next rollout loads.
- u: uncertain. The line records that, and the next rollout loads.
- q: quit.

Labels are appended to a JSON-lines file, one line per recorded state, flushed and fsynced at once, so a quit or a
crash loses nothing already marked. Each line holds what rebuilds the problem exactly: the domain's flat
``configuration`` and ``goal``, for ``domain.problem_from_configuration``."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from tamp_ocp.workers.labels import SEGMENT, LabelFile, LabelsError, SegmentCursor, label_row, read_rollout_file
from viz.recording import Recording, RecordingError

WAIT_S = 1.0  # online: how often the folder is looked at again while no new rollout has come
VIEW_HOLD_S = 3.0  # after each camera report during a hold, a client's camera is still put back whenever it moved (s)
KEY_REPORT_S = 10.0  # how long after an arrow key, and after each correction, the hold waits for the client's report (s)
REST_S = 0.5  # a view a client reported and kept this long is where its camera rests: what an arrow key puts back (s)


def rollout_files(folder: str | Path, follow: bool = False) -> list[Path]:
    folder = Path(folder)
    files = sorted(folder.glob("rollout_*.npz"))
    if not files:
        how = ("a run with part2=online writes one per structured rollout: try again once its rollouts have started" if follow else
               "`python run.py mode=eval checkpoint=RUN eval.record=20 hydra.run.dir=DIR` saves 20 in DIR/rollouts")
        raise RecordingError(f"{folder}: no rollout_*.npz; {how}")
    return files


def read_rollout(path: Path) -> tuple[np.ndarray, np.ndarray, bool, dict]:
    """(configurations (T + 1, C), goal (n,), success, meta) of a saved rollout, or a named :class:`RecordingError`."""
    try:
        return read_rollout_file(path)
    except LabelsError as e:
        raise RecordingError(str(e)) from e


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


def _pose(camera) -> np.ndarray:
    """(9,) a viser camera's position, look-at point and up direction."""
    return np.concatenate([camera.position, camera.look_at, camera.up_direction])


class _View:
    """One client's camera as its reports came: ``current`` (9,) since ``since`` (monotonic s), the last view it
    kept for ``REST_S`` before that, and the view ``target`` held until ``hold_until``."""

    def __init__(self, pose: np.ndarray, now: float):
        self.current, self.since, self.rested = pose, now, pose
        self.target, self.hold_until = pose, -np.inf

    def report(self, pose: np.ndarray, now: float) -> None:
        if np.allclose(pose, self.current, atol=1e-6):
            return
        if now - self.since >= REST_S:
            self.rested = self.current
        self.current, self.since = pose, now

    def resting(self, now: float) -> np.ndarray:
        return self.current if now - self.since >= REST_S else self.rested


class Labeller:
    """The labelling server over the rollouts in ``folder``, appending to ``labels``. ``press(key)`` is what each key
    and button does ('right', 'left', 'space', 'u', 'q'); ``done`` is set after q or, offline, after the last
    rollout. ``follow`` (online): the newest rollout not yet seen comes next, and when none is left the viewer
    waits for the run's next one."""

    def __init__(self, folder: str | Path, labels: str | Path, host: str = "127.0.0.1", port: int = 8080, follow: bool = False):
        import viser

        from viz.app import check_port
        from viz.scenes import make_scene

        self.folder, self.follow, self.seen = Path(folder), follow, set()
        self.files = rollout_files(folder, follow)
        self.labels = LabelFile(labels)  # a damaged file: a named error before anything is served
        check_port(host, port)
        self.domain = rollout_domain(self.files[0])
        self.sim = self.domain.make_sim()
        self.server = viser.ViserServer(host=host, port=port, label="tamp_ocp · labelling", verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self._make_scene = make_scene
        self.done = threading.Event()
        self._lock = threading.Lock()
        self._keys = ThreadPoolExecutor(max_workers=1)  # the page's keys, one at a time in the order they came
        self._views: dict[int, _View] = {}  # each client's camera, as it reports it
        self.server.on_client_connect(self._client_connected)
        gui = self.server.gui
        self.status = gui.add_markdown("")
        for label, key, hotkey in (("← earlier", "left", "arrowleft"), ("later →", "right", "arrowright"),
                                   ("mistake in this segment (space)", "space", "space"), ("uncertain (u)", "u", "u"), ("quit (q)", "q", "q")):
            gui.add_button(label).on_click(lambda _, k=key: self.press(k))
            gui.add_command(label, hotkey=hotkey).on_trigger(self._hotkey(key))
        self.index, self.cursor, self.scene = -1, None, None
        self._next_rollout()
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

    # -- keys --------------------------------------------------------------------------------------------
    def press(self, key: str) -> None:
        with self._lock:
            if self.done.is_set():
                return
            if key == "q":
                self._finish("quit")
                return
            if self.cursor is None:  # online, waiting for the run's next rollout
                return
            marked, next_rollout = self.cursor.press(key)
            if marked:
                self.labels.append([label_row(self.domain, self.rec.seed, self.path.name, t, self.cursor.start, label,
                                              self.configurations[t], self.goal) for t, label in marked])
            if next_rollout:
                self._next_rollout()  # after a mark, or off either end: a new rollout, as the report's interface did
            else:
                self._show_status()

    def _hotkey(self, key: str):
        """The page's key ``key``. :meth:`press` takes the lock the player holds, so it runs on the key thread."""

        async def trigger(_) -> None:
            if key in ("right", "left"):
                self._hold_views()
            self._keys.submit(self.press, key)

        return trigger

    # -- the camera under the arrow keys -----------------------------------------------------------------
    # viser's camera controls turn the view with the arrow keys too (they listen on the whole page). The labeller
    # puts each client's camera back where it rested before the key. Nothing orders the key's message before the
    # camera reports of the turn the key starts (CI saw the view kept turned), so the view to put back is not the one
    # at the key's callback but the last one the client kept for REST_S, judged by when its reports came; corrections
    # are made as the reports come, not by a poll. A hold only grows: on a busy page the turn's first report came 3.2 s
    # after the key's first one, after a hold cut to 3 s from that report had ended (the view was kept turned).
    # Everything below runs on viser's event loop (async callbacks).
    async def _client_connected(self, client) -> None:
        self._views[client.client_id] = _View(_pose(client.camera), time.monotonic())
        client.camera.on_update(self._camera_reported)

    def _hold_views(self) -> None:
        now = time.monotonic()
        for client in self.server.get_clients().values():
            view = self._views.get(client.client_id)
            if view is None:
                continue
            if view.hold_until < now:  # not already held: from the view it rested at before the key
                view.target = view.resting(now)
            view.hold_until = now + KEY_REPORT_S

    async def _camera_reported(self, camera) -> None:
        view, now = self._views.get(camera.client.client_id), time.monotonic()
        if view is None:
            return
        view.report(_pose(camera), now)
        if now <= view.hold_until:
            if np.allclose(view.current, view.target, atol=1e-4):
                view.hold_until = max(view.hold_until, now + VIEW_HOLD_S)  # the controls may still ease the view
                return
            # Position first: viser's position setter moves the look-at point with it (a look-at set before would
            # be shifted by the turn). Each setter sends only a value that differs from its copy, the client's report.
            camera.position, camera.look_at, camera.up_direction = view.target[:3], view.target[3:6], view.target[6:]
            view.hold_until = max(view.hold_until, now + KEY_REPORT_S)  # until the client's report of it (a busy page is slow)

    @property
    def start(self) -> int:
        return self.cursor.start if self.cursor is not None else 0

    # -- display -----------------------------------------------------------------------------------------
    def _next_file(self) -> Path | None:
        if not self.follow:
            self.index += 1
            return self.files[self.index] if self.index < len(self.files) else None
        fresh = [f for f in sorted(self.folder.glob("rollout_*.npz"), reverse=True) if f.name not in self.seen]
        return fresh[0] if fresh else None

    def _next_rollout(self) -> None:
        path = self._next_file()
        if path is None:
            if not self.follow:
                self._finish("every rollout seen")
                return
            self.cursor = None
            self.status.content = f"**waiting** for the run's next rollout in {self.folder}. {self.labels.lines} lines in {self.labels.path.name}"
            return
        self.path = path
        self.seen.add(path.name)
        self.rec, self.configurations, self.goal = load_rollout(path, self.domain, self.sim)
        self.cursor = SegmentCursor(len(self.configurations))
        if self.scene is None or self.domain.name == "pick2d":  # pick2d colours each problem's targets; robosuite's scene stays
            self.server.scene.reset()
            self.scene = self._make_scene(self.server, self.rec)
        self.scene.rec = self.rec
        self.scene.pose(0)
        self._show_status()

    def _show_status(self) -> None:
        end = min(self.start + SEGMENT, len(self.configurations)) - 1
        which = f"rollout {len(self.seen)}, online" if self.follow else f"rollout {self.index + 1} of {len(self.files)}"
        self.status.content = (f"**{which}** ({self.path.name}, "
                               f"{'succeeded' if self.rec.success else 'failed'}): steps {self.start}–{end} of "
                               f"{len(self.configurations) - 1}. {self.labels.lines} lines in {self.labels.path.name}")

    def _finish(self, why: str) -> None:
        self.status.content = f"**done** ({why}): {self.labels.lines} lines in {self.labels.path}"
        self.done.set()

    def _play(self) -> None:
        k = 0
        while not self.done.is_set():
            with self._lock:
                if self.cursor is None and not self.done.is_set():
                    self._next_rollout()  # online: has the run written a new one?
                waiting = self.cursor is None
                if not waiting and not self.done.is_set():
                    steps = range(self.start, min(self.start + SEGMENT, len(self.configurations)))
                    self.scene.pose(steps[k % len(steps)])
            k += 1
            time.sleep(WAIT_S if waiting else self.rec.dt)

    def close(self) -> None:
        self.done.set()
        self._player.join(timeout=2.0)
        self._keys.shutdown(wait=True, cancel_futures=True)
        self.server.stop()
        if hasattr(self.sim, "close"):
            self.sim.close()
