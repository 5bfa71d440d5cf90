"""The viewer: a viser server showing one :class:`~viz.recording.Recording`.

GUI: a step slider, play/pause and speed; the task plan, each action with what happened to it (executed, its
post-conditions failed and which, or its OCP infeasible), the executing one marked; the executing action's OCP
solution (green) and the initial guess it started from (orange: a policy rollout τ̂ where the run used one) as
grip-site paths, with its solve time, SQP iterations and horizon beside them. ``show(step)`` is what the slider
calls; tests call it directly."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from tamp_ocp.errors import TampOcpError
from viz.recording import Recording
from viz.scenes import make_scene

SOLUTION_COLOUR, GUESS_COLOUR, ITERATE_COLOUR = (40, 170, 60), (240, 140, 20), (60, 90, 230)


class ViewerError(TampOcpError):
    """The viewer could not start: the message names the cause and the fix."""


def check_port(host: str, port: int) -> None:
    """Raise :class:`ViewerError` if ``port`` is taken on ``host`` (viser would quietly move to the next one, and the
    printed address would not be the one asked for); port 0 asks the OS for a free one."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            raise ViewerError(f"port {port} on {host} is in use ({e.strerror}): pass --port with a free one, or --port 0 "
                              f"for any") from e


def plan_markdown(rec: Recording, current: int) -> str:
    """The actions tried, in order, each with its outcome; ``current`` (index into ``rec.actions``) in bold."""
    lines = [f"**{'SUCCESS' if rec.success else 'FAILED'}** · {rec.domain}, {rec.n_objects} object(s), seed {rec.seed}", ""]
    for i, a in enumerate(rec.actions):
        status = {"executed": "post ✓", "post_failed": "post ✗ " + ", ".join(a.get("failed", [])),
                  "infeasible": "OCP infeasible"}.get(a.get("status"), a.get("status", ""))
        text = f"{i + 1}. {a['action']}: {status}"
        lines.append(f"- {'▶ **' + text + '**' if i == current else text}")
    return "\n".join(lines)


def action_markdown(rec: Recording, current: int) -> str:
    if current < 0:
        return "before the first action"
    a = rec.actions[current]
    return (f"**{a['action']}**: horizon {a.get('horizon')}, {a.get('iterations')} SQP iterations, {a.get('solve_time_s', 0.0):.2f} s; "
            f"green: the OCP's solution, orange: the guess it started from")


class Viewer:
    """A running viewer of ``rec`` on ``http://host:port`` (``port`` 0: any free port; ``url`` says which)."""

    def __init__(self, rec: Recording, host: str = "127.0.0.1", port: int = 8080):
        import viser

        check_port(host, port)
        self.rec = rec
        self.server = viser.ViserServer(host=host, port=port, label=f"tamp_ocp · {rec.folder}", verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self.scene = make_scene(self.server, rec)
        gui = self.server.gui
        self.step = gui.add_slider("step", min=0, max=max(rec.n_steps - 1, 1), step=1, initial_value=0)
        self.playing = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_slider("speed", min=0.25, max=8.0, step=0.25, initial_value=1.0)
        self.paths = gui.add_checkbox("OCP solution and guess", initial_value=True)
        self.iterate = gui.add_slider("SQP iterate", min=0, max=1, step=1, initial_value=0)  # 0: none drawn
        self.iterate_text = gui.add_markdown("")
        self.collisions = gui.add_checkbox("collision geometry", initial_value=False)
        self.action_text = gui.add_markdown(action_markdown(rec, -1))
        self.plan_text = gui.add_markdown(plan_markdown(rec, -1))
        self.step.on_update(lambda _: self.show(int(self.step.value)))
        self.paths.on_update(lambda _: self._draw_paths(self.rec.action_at(int(self.step.value))))
        self.collisions.on_update(lambda _: self.scene.show_collisions(bool(self.collisions.value)))
        self.iterate.on_update(lambda _: self._draw_iterate(self.rec.action_at(int(self.step.value)), int(self.iterate.value)))
        self._shown_action: int | None = None
        self._stop = threading.Event()
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()
        self.show(0)

    def show(self, step: int) -> None:
        """Pose the scene at ``step`` and show the action executing there with its OCP."""
        step = int(np.clip(step, 0, self.rec.n_steps - 1))
        with self.server.atomic():
            self.scene.pose(step)
            current = self.rec.action_at(step)
            if current != self._shown_action:
                self.plan_text.content = plan_markdown(self.rec, current)
                self.action_text.content = action_markdown(self.rec, current)
                self._draw_paths(current)
                self._shown_action = current
                self.iterate.max = max(self.rec.iterate_count(current), 1)
                self.iterate.value = 0
                self._draw_iterate(current, 0)

    def _draw_paths(self, current: int) -> None:
        for name in ("solution", "guess"):
            self.server.scene.remove_by_name(f"/ocp/{name}")
        if current < 0 or not self.paths.value:
            return
        for name, xs, colour in (("solution", self.rec.knots[current], SOLUTION_COLOUR), ("guess", self.rec.guesses[current], GUESS_COLOUR)):
            points = self.scene.grip_path(xs)
            if len(points) >= 2:
                self.server.scene.add_spline_catmull_rom(f"/ocp/{name}", points, color=colour, thickness=0.01 if self.rec.domain == "robosuite" else 0.06)

    def _draw_iterate(self, current: int, k: int) -> None:
        """Iterate ``k`` (1-based; 0: none) of action ``current``'s SQP, in blue, with its cost and violation."""
        self.server.scene.remove_by_name("/ocp/iterate")
        n = self.rec.iterate_count(current)
        if k < 1 or k > n:
            self.iterate_text.content = f"{n} SQP iterates recorded; the slider draws one" if n else "no SQP iterates recorded"
            return
        cost, violation, accepted = self.rec.iterate_stats[current, k - 1]
        self.iterate_text.content = (f"iterate {k} of {n} (blue): cost {cost:.4g}, violation {violation:.2g}, "
                                     f"{'accepted' if accepted else 'rejected'}")
        points = self.scene.grip_path(self.rec.iterates[current, k - 1])
        if len(points) >= 2:
            self.server.scene.add_spline_catmull_rom("/ocp/iterate", points, color=ITERATE_COLOUR, thickness=0.008 if self.rec.domain == "robosuite" else 0.05)

    def _play(self) -> None:
        while not self._stop.is_set():
            if self.playing.value:
                nxt = int(self.step.value) + 1
                if nxt >= self.rec.n_steps:
                    self.playing.value = False
                else:
                    self.step.value = nxt  # on_update poses the scene
            time.sleep(self.rec.dt / max(float(self.speed.value), 1e-3))

    def close(self) -> None:
        self._stop.set()
        self._player.join(timeout=2.0)
        self.server.stop()


class RunViewer:
    """A training run directory on ``http://host:port``: its metrics as plots that refresh while it trains
    (:class:`~viz.metrics.RunView`)."""

    def __init__(self, run_dir, host: str = "127.0.0.1", port: int = 8080, refresh_s: float = 5.0):
        import viser

        from viz.metrics import RunView, read_metrics

        read_metrics(run_dir)  # not a run directory: a named error before anything is served
        check_port(host, port)
        self.server = viser.ViserServer(host=host, port=port, label=f"tamp_ocp · {run_dir}", verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self.view = RunView(self.server, run_dir, refresh_s)

    def close(self) -> None:
        self.view.close()
        self.server.stop()
