"""The viewer (viz/): a recorded pick2d run with horizons ≤ 10 played back against what MuJoCo left, the Sawyer posed by
Pinocchio against MuJoCo's bodies, the page drawn in headless Chromium, and the named errors of bad input."""

import contextlib
import json
import shutil
import socket
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tamp_ocp.domains import make_domain
from tamp_ocp.domains.pick2d import Pick2DProblem
from tamp_ocp.tamp import TampExpert, write_run
from tamp_ocp.task import FastDownwardPlanner
from viz import Labeller, LabelsError, RecordingError, Viewer, ViewerError, load_recording
from viz.__main__ import main as viz_main

HORIZONS = {"moveto_and_grasp": 10, "transfer": 10, "place_and_retreat": 7}
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def pick2d_run(tmp_path_factory):
    """A solved 1-object pick2d problem written by write_run, and the MuJoCo state it ended in."""
    domain = make_domain("pick2d", n_objects=1, horizons=HORIZONS)
    problem = Pick2DProblem(np.array([1.0, -2.2, np.pi / 2]), np.array([[1.0, 0.2]]), np.array([4]), seed=7)
    sim = domain.make_sim()
    result = TampExpert(domain, FastDownwardPlanner(timeout_s=20), record_iterates=True).solve(sim, problem)
    assert result.success, result.message
    out = tmp_path_factory.mktemp("pick2d_run")
    write_run(out, result, domain, problem)
    return out, sim.state(), problem


def test_a_recorded_run_holds_every_step_of_every_action_and_ends_where_mujoco_did(pick2d_run):
    out, final, problem = pick2d_run
    rec = load_recording(out)
    assert rec.domain == "pick2d" and rec.success and rec.n_steps == 1 + sum(a["horizon"] for a in rec.actions)
    assert np.allclose(rec.scene[0], problem.objects.ravel()) and np.allclose(rec.configurations[0][:3], problem.robot_q)
    assert np.allclose(rec.scene[-1], final.objects.ravel()) and np.allclose(rec.configurations[-1], final.robot)
    assert rec.step_action[0] == -1 and [len(rec.steps_of(i)) for i in range(3)] == [a["horizon"] for a in rec.actions]
    for i, a in enumerate(rec.actions):  # each OCP's knots: its horizon + 1 rows, then NaN
        assert np.isfinite(rec.knots[i, : a["horizon"] + 1]).all() and np.isnan(rec.knots[i, a["horizon"] + 1:]).all()
        assert np.isfinite(rec.guesses[i, : a["horizon"] + 1]).all()
        # the solver callback kept one iterate per SQP iteration the solver counted; where the last one left z is the solution
        assert rec.iterate_count(i) == a["iterations"] >= 1
        assert np.allclose(rec.iterates[i, a["iterations"] - 1, : a["horizon"] + 1], rec.knots[i, : a["horizon"] + 1])


def _non_loopback_address() -> str | None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))  # no packet is sent: this only picks the outgoing interface
            address = s.getsockname()[0]
        except OSError:
            return None
    return None if address.startswith("127.") else address


def test_the_viewer_serves_its_page_and_poses_the_robot_and_object_of_each_step(pick2d_run):
    out, final, _ = pick2d_run
    rec = load_recording(out)
    viewer = Viewer(rec, port=0)
    try:
        page = urllib.request.urlopen(viewer.url, timeout=10).read().decode()
        assert "<html" in page.lower()
        outside = _non_loopback_address()
        if outside is not None:  # by default the viewer listens on 127.0.0.1 only, not on the machine's other addresses
            with pytest.raises(OSError):
                socket.create_connection((outside, int(viewer.url.rsplit(":", 1)[1])), timeout=2).close()
        viewer.step.value = rec.n_steps - 1  # as the slider does: its callback poses the scene
        x, y, yaw = final.robot[:3]
        assert np.allclose(viewer.scene.robot.position, (x, y, viewer.scene.HEIGHT))
        assert np.allclose(viewer.scene.robot.wxyz, (np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)), atol=1e-6)
        assert np.allclose(viewer.scene.objects[0].position[:2], final.objects[0])
        assert "▶ **3. place_and_retreat(obj0, targ4)" in viewer.plan_text.content
        solution = viewer.scene.grip_path(rec.knots[2])
        assert len(solution) == rec.actions[2]["horizon"] + 1
        viewer.step.value = 1
        assert "▶ **1. moveto_and_grasp(obj0)" in viewer.plan_text.content
        assert viewer.iterate.max == rec.iterate_count(0)
        viewer.iterate.value = 1
        assert viewer.iterate_text.content.startswith(f"iterate 1 of {rec.iterate_count(0)} (blue): cost ")
    finally:
        viewer.close()


VIEWPORT = {"width": 1400, "height": 900}
SCENE_PIXELS = (slice(160, 820), slice(0, 960))  # rows, columns: clear of the GUI panel, the notice and the axes gizmo


def _blue_centroid(png) -> np.ndarray:
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB")).astype(int)[SCENE_PIXELS]
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mask = (b > 120) & (b - r > 70) & (b - g > 50)  # the robot body's blue (50, 75, 200), shaded
    assert mask.sum() > 200, f"no robot in {png}: {mask.sum()} blue pixels"
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


@contextlib.contextmanager
def _page(url: str, ready_text: str, wait_s: float = 60.0):
    """A page of ``url`` in headless Chromium (software WebGL), once ``ready_text`` shows in the GUI."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
                                                                    "--enable-unsafe-swiftshader"])
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(url)
            page.get_by_text(ready_text).wait_for(timeout=wait_s * 1000)
            yield page
        finally:
            browser.close()


def _screenshot(url: str, png, wait_s: float = 60.0) -> np.ndarray:
    """A PNG of ``url`` taken once the GUI is up and the robot is drawn; its robot centroid."""
    with _page(url, "collision geometry", wait_s) as page:
        deadline = time.monotonic() + wait_s
        while True:  # the scene arrives after the GUI: until the robot's pixels show
            page.screenshot(path=str(png))
            try:
                _blue_centroid(png)
                break
            except AssertionError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(1.0)
        time.sleep(2.0)  # the rest of the scene, drawn
        page.screenshot(path=str(png))
        return _blue_centroid(png)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_headless_chromium_draws_the_robot_where_it_stands_at_the_first_and_last_step(pick2d_run, tmp_path):
    pytest.importorskip("playwright")
    out, final, problem = pick2d_run
    rec = load_recording(out)
    viewer = Viewer(rec, port=0)
    viewer.server.initial_camera.position = (1.0, -1.0, 14.0)  # straight down: image right is world x, image up world y
    viewer.server.initial_camera.look_at = (1.0, -1.0, 0.0)
    viewer.server.initial_camera.up = (0.0, 1.0, 0.0)
    try:
        centroids = []
        for step in (0, rec.n_steps - 1):
            viewer.step.value = step
            centroids.append(_screenshot(viewer.url, tmp_path / f"step{step}.png"))
        moved = final.robot[:2] - problem.robot_q[:2]  # world metres
        shift = centroids[1] - centroids[0]  # pixels: +x right, +y down
        assert abs(moved[1]) > 1.0 and np.sign(-shift[1]) == np.sign(moved[1]) and abs(shift[1]) > 20, (moved, shift)
        assert abs(shift[0]) < abs(shift[1])  # it moved mostly along y, on the screen too
    finally:
        viewer.close()


def test_the_sawyer_meshes_stand_where_mujoco_has_its_links():
    import viser

    from tamp_ocp.domains.robosuite import RobosuiteDomain
    from viz.recording import Recording
    from viz.scenes import RobosuiteScene, _wxyz

    domain = RobosuiteDomain(n_objects=1)
    sim = domain.make_sim()
    state = domain.reset(sim, domain.sample_problem(3))
    rec = Recording(None, "robosuite", 1, list(domain.names), 3, False, [], [], state.robot[None], domain.scene_pose(state)[None],
                    np.array([-1]), np.zeros((0, 1, 8)), np.zeros((0, 1, 8)), np.zeros((0, 0, 1, 8)), np.zeros((0, 0, 3)), domain.control_dt, {})
    server = viser.ViserServer(port=0, verbose=False)
    try:
        scene = RobosuiteScene(server, rec)
        scene.pose(0)
        mj = sim.env.sim
        links = set()
        for i, h in scene.meshes.items():  # each visual mesh drawn on its link, the link where MuJoCo has its body
            g = scene.visual.geometryObjects[i]
            assert np.allclose(h.position, scene.visual_data.oMg[i].translation) and np.allclose(h.wxyz, _wxyz(scene.visual_data.oMg[i].rotation))
            body = "robot0_" + scene.robot.model.frames[g.parentFrame].name
            if body in mj.model.body_names:
                link, b = scene.data.oMf[g.parentFrame], mj.model.body_name2id(body)
                assert np.allclose(link.translation, mj.data.body_xpos[b], atol=1e-6), g.name
                assert np.allclose(link.rotation, mj.data.body_xmat[b].reshape(3, 3), atol=1e-6), g.name
                links.add(body)
        assert {f"robot0_right_l{k}" for k in range(7)} <= links, links
        assert np.allclose(scene.objects[0].position, state.object_centre(0), atol=1e-9)
        for closing in (False, True):  # the fingers drawn as far apart as MuJoCo's finger tips, open and shut
            if closing:
                for _ in range(15):
                    sim.step(np.r_[np.zeros(7), 1.0])
                state = sim.state()
                rec.configurations, rec.scene = state.robot[None], domain.scene_pose(state)[None]
                scene.pose(0)
            tips = [mj.data.body_xpos[mj.model.body_name2id(f"gripper0_right_{s}_finger_tip")] for s in ("l", "r")]
            drawn = np.linalg.norm(np.subtract(scene.fingers[0].position, scene.fingers[1].position))
            assert abs(drawn - np.linalg.norm(tips[0] - tips[1])) < 1e-3, (closing, drawn)
        assert state.finger_gap < 0.0  # they did shut
    finally:
        server.stop()
        sim.close()


def test_bad_input_gets_a_named_error(pick2d_run, tmp_path):
    out, _, _ = pick2d_run
    with pytest.raises(RecordingError, match="no such file"):
        load_recording(tmp_path / "nothing")
    with pytest.raises(RecordingError, match="a pick2d run, not robosuite"):
        load_recording(out, expect_domain="robosuite")
    old = tmp_path / "old"  # a run written before the viewer: no scene poses
    old.mkdir()
    shutil.copy(out / "result.json", old / "result.json")
    with np.load(out / "trajectory.npz") as z:
        np.savez(old / "trajectory.npz", **{k: z[k] for k in z.files if k not in ("scene", "step_action")})
    with pytest.raises(RecordingError, match="written by an older tamp_ocp"):
        load_recording(old)
    (old / "result.json").write_text(json.dumps({"domain": "pick2d"})[:-3])
    with pytest.raises(RecordingError, match="not readable JSON"):
        load_recording(old)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ViewerError, match=f"port {port} on 127.0.0.1 is in use"):
            Viewer(load_recording(out), port=port)
        assert viz_main([str(out), "--port", str(port)]) == 2
    assert viz_main([str(tmp_path / "nothing")]) == 2


@pytest.fixture(scope="module")
def rollouts(tmp_path_factory):
    """Three saved 30-step pick2d rollouts of a policy that drives at a constant 0.5 m/s along x and y, as mode=eval
    eval.record=3 writes them."""
    import torch
    from tensordict.nn import TensorDictModule

    from tamp_ocp.runtime.evaluation import evaluate

    domain = make_domain("pick2d", n_objects=1)
    drive = torch.tensor([0.5, 0.5, 0.0, 0.0])
    policy = TensorDictModule(lambda obs: drive.expand(obs.shape[:-1] + (4,)), in_keys=["observation"], out_keys=["action"])
    folder = tmp_path_factory.mktemp("eval") / "rollouts"
    result = evaluate(domain, policy, [domain.sample_problem(s) for s in (11, 12, 13)], max_steps=30, progress=False, record=3, record_dir=folder)
    assert result["success_rate"] == 0.0
    return folder, domain


def test_a_saved_rollout_rebuilds_every_step_in_the_simulator(rollouts):
    from viz.labelling import load_rollout, rollout_files

    folder, domain = rollouts
    files = rollout_files(folder)
    assert [f.name for f in files] == ["rollout_11.npz", "rollout_12.npz", "rollout_13.npz"]
    sim = domain.make_sim()
    rec, configurations, goal = load_rollout(files[0], domain, sim)
    problem = domain.sample_problem(11)
    assert len(configurations) == 31 and rec.n_steps == 31 and np.array_equal(goal, problem.goal)
    assert np.allclose(rec.configurations[0][:3], problem.robot_q) and np.allclose(rec.scene[0], problem.objects.ravel())
    state = domain.reset(sim, domain.problem_from_configuration(configurations[17], goal))  # any step: the problem exactly
    assert np.allclose(domain.configuration(sim, state), configurations[17])


def test_labelling_keys_in_the_page_append_the_reports_tuples(rollouts, tmp_path):
    from tamp_ocp.workers.labels import LabelFile, mark_rows

    assert mark_rows(14) == [(14, "during"), (8, "after"), (2, "after")]
    assert mark_rows(36)[-1] == (6, "after") and len(mark_rows(36)) == 6
    folder, domain = rollouts
    labels = tmp_path / "labels.jsonl"
    lab = Labeller(folder, labels, port=0)

    def views():  # each client's camera position and look-at point: a turn moves either
        return [np.concatenate([c.camera.position, c.camera.look_at]) for c in lab.server.get_clients().values()]

    try:
        if CHROMIUM is not None and _has_playwright():
            with _page(lab.url, "mistake in this segment (space)") as page:
                time.sleep(1.0)
                before = views()
                page.keyboard.down("ArrowRight")  # held: viser's camera controls turn the view meanwhile
                time.sleep(0.3)
                page.keyboard.up("ArrowRight")
                moved, start = False, time.monotonic()
                while time.monotonic() < start + 15.0:  # the controls ease the view after the key; the labeller puts it back
                    time.sleep(0.1)
                    after = views()
                    moved |= not np.allclose(before, after, atol=1e-3)
                    if np.allclose(before, after, atol=1e-3) and (moved or time.monotonic() > start + 4.0):
                        break
                time.sleep(1.0)
                after = views()
                held = {i: (v.current, v.target, v.rested) for i, v in lab._views.items()}  # to read a failure by
                assert len(before) == 1 and np.allclose(before, after, atol=1e-3), (before, after, held)  # put back, and it stays
                for key in ("Space", "u", "q"):
                    page.keyboard.press(key)
                    time.sleep(0.5)  # one key at a time, as a person presses them
        else:  # no browser here: the same keys through the handlers the page calls
            for key in ("right", "space", "u", "q"):
                lab.press(key)
        assert lab.done.wait(10.0)
    finally:
        lab.close()
    rows = [json.loads(line) for line in labels.read_text().splitlines()]
    assert [(r["rollout"], r["t"], r["label"]) for r in rows] == [("rollout_11.npz", 6, "during"), ("rollout_11.npz", 0, "after"),
                                                                ("rollout_12.npz", 0, "uncertain")]
    state = domain.reset(domain.make_sim(), domain.problem_from_configuration(np.array(rows[0]["configuration"]), np.array(rows[0]["goal"])))
    assert np.allclose(state.robot[:3], load_rollout_step(folder / "rollout_11.npz", 6)[:3])  # the line rebuilds step 6
    assert LabelFile(labels).lines == 3
    with open(labels, "a") as f:  # a crash mid-write: the last line cut short
        f.write('{"domain": "pick2d", "t": 3')
    with pytest.raises(LabelsError, match=r"labels.jsonl:4: not a label line"):
        Labeller(folder, labels, port=0)
    assert len(labels.read_text().splitlines()) == 4  # nothing lost or rewritten


def load_rollout_step(path, t):
    with np.load(path) as z:
        return z["configurations"][t]


def _has_playwright() -> bool:
    try:
        import playwright  # noqa: F401
    except ImportError:
        return False
    return True


def test_the_mistake_targets_follow_the_reports_exponential_and_the_classifier_learns_them(rollouts, tmp_path):
    import math

    import torch

    from tamp_ocp.policy import MistakeClassifier, classifier_loss, mistake_targets
    from tamp_ocp.workers import LabelFile, label_dataset, mark_rows

    t, marked = torch.tensor([12, 6, 0, 18]), torch.tensor([12, 12, 12, 12])
    assert torch.allclose(mistake_targets(t, marked), torch.tensor([1.0, math.exp(-1), math.exp(-2), 0.0]))  # by hand
    folder, domain = rollouts
    with np.load(folder / "rollout_12.npz") as z:
        configurations, goal = z["configurations"], z["goal"]
    labels = LabelFile(tmp_path / "labels.jsonl")
    labels.append([{"domain": "pick2d", "n_objects": 1, "seed": 12, "rollout": "rollout_12.npz", "t": s, "marked_t": 24, "label": lab,
                    "configuration": configurations[s].tolist(), "goal": goal.tolist()} for s, lab in mark_rows(24)])
    sim = domain.make_sim()
    obs, targets = label_dataset(domain, sim, LabelFile(labels.path).rows)
    assert obs.shape == (5, domain.observation_size) and torch.allclose(targets, torch.exp(-torch.arange(5.0)))
    domain.reset(sim, domain.problem_from_configuration(configurations[24], goal))
    assert np.allclose(obs[0].numpy(), domain.observe_state(domain.read_state(sim)), atol=1e-6)  # the marked state, rebuilt
    assert not np.allclose(obs[0].numpy(), obs[4].numpy())
    nothing = label_dataset(domain, sim, [dict(LabelFile(labels.path).rows[0], label="uncertain")])  # an online run's first lines
    assert nothing[0].shape == (0, domain.observation_size) and nothing[1].shape == (0,)
    torch.manual_seed(0)
    model = MistakeClassifier(domain.observation_size, obs_scale=torch.as_tensor(domain.policy_spec()["obs_scale"]))
    assert [m.out_features for m in model.net if isinstance(m, torch.nn.Linear)] == [64, 64, 1]  # the Appendix's 2 × 64
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    first = float(classifier_loss(model, obs, targets))
    for _ in range(200):
        opt.zero_grad()
        classifier_loss(model, obs, targets).backward()
        opt.step()
    p = model.probability(obs).detach()
    assert float(classifier_loss(model, obs, targets)) < first and torch.all(p[:-1] > p[1:]), p  # the marked state likeliest


def test_the_scripted_labeller_marks_the_segment_where_an_object_is_first_knocked(rollouts, tmp_path):
    from tamp_ocp.workers.labels import ScriptedLabeller

    folder, domain = rollouts
    with np.load(folder / "rollout_11.npz") as z:
        c = z["configurations"].copy()
    labeller = ScriptedLabeller(domain, threshold=0.35)
    assert labeller.first_mistake(c) is None  # the robot drives by: no object moved
    assert len(c) == 31
    c[20:, 4:6] += np.linspace(0.0, 1.0, 11)[:, None] * [1.0, 0.0]  # from step 21 on, the object slides 0.1 m a step, unheld
    m = labeller.first_mistake(c)
    assert m == 24  # by hand: 0.4 m by step 24 is the first sum past 0.35 m
    keys = labeller.keys(c)
    assert keys == ["right"] * (len(keys) - 1) + ["space"]
    start = 6 * (len(keys) - 1)
    assert start <= m < start + 12  # the marked segment holds the mistake, and no earlier one did
    early = ScriptedLabeller(domain, threshold=0.05)  # past 0.05 m at step 21: in view from the segment at 12
    assert early.first_mistake(c) == 21 and early.keys(c) == ["right", "right", "space"]
    assert ScriptedLabeller(domain, threshold=0.05, delay=1).keys(c) == ["right", "right", "right", "space"]  # one segment late
    assert ScriptedLabeller(domain, threshold=0.35, delay=1).keys(c) == ["right"] * 4  # too late: the segment ran off the end
    assert ScriptedLabeller(domain, threshold=0.35, noise=1.0).keys(c) == ["space"]  # every decision wrong: marks at once
    lab = Labeller(folder, tmp_path / "labels.jsonl", port=0)  # the same keys through the interface
    try:
        lab.configurations = c
        for key in keys:
            lab.press(key)
    finally:
        lab.close()
    rows = [json.loads(line) for line in (tmp_path / "labels.jsonl").read_text().splitlines()]
    assert rows[0]["label"] == "during" and rows[0]["t"] == start and np.allclose(rows[0]["configuration"], c[start])


def test_a_run_directory_shows_its_metrics_and_follows_the_run_as_it_writes(rollouts, tmp_path):
    from tamp_ocp.runtime.metrics import MetricsLog
    from viz import RunViewer

    log = MetricsLog(tmp_path)
    for i in range(3):  # as a run writes them, one row per iteration
        log.write({"iteration": i, "elapsed_s": 60.0 * i, "D_task": 10 * i, "D_motion": 100 * i, "D_neg": i, "plans_done": i,
                   "refine_s_per_step": 0.03, "rollouts": 2 * i, "rollout_successes": i})
    viewer = RunViewer(tmp_path, port=0, refresh_s=3600)
    try:
        minutes, d_task, d_motion, d_neg = viewer.view.charts["dataset rows"].data
        assert np.allclose(minutes, [0, 1, 2]) and np.allclose(d_motion, [0, 100, 200]) and np.allclose(d_neg, [0, 1, 2])
        success = viewer.view.charts["structured rollouts that succeeded (fraction so far)"].data[1]
        assert np.isnan(success[0]) and np.allclose(success[1:], 0.5)  # no rollout yet, then 1 of 2 and 2 of 4
        log.write({"iteration": 3, "elapsed_s": 180.0, "D_task": 30, "D_motion": 300, "D_neg": 3, "plans_done": 3,
                   "refine_s_per_step": 0.02, "rollouts": 6, "rollout_successes": 6})
        (tmp_path / "eval").mkdir()
        (tmp_path / "eval" / "eval.json").write_text(json.dumps({"success_rate": 0.75, "problems": 200}))
        with open(tmp_path / "metrics.csv", "a") as f:
            f.write("4,240.0,40")  # a row cut short by a kill mid-write
        viewer.view.refresh()
        minutes, _, d_motion, _ = viewer.view.charts["dataset rows"].data
        assert np.allclose(minutes, [0, 1, 2, 3]) and d_motion[-1] == 300
        assert "`eval/eval.json`: success 75.0% of 200 problems" in viewer.view.evals.content
        assert viewer.view.latest.path is None and "none yet" in viewer.view.latest.text.content
        latest = tmp_path / "rollouts" / "latest"  # the run's checkpoints save its newest structured rollout here
        latest.mkdir(parents=True)
        shutil.copy(rollouts[0] / "rollout_11.npz", latest / "rollout_000003.npz")
        viewer.view.refresh()
        assert viewer.view.latest.path.name == "rollout_000003.npz" and viewer.view.latest.rec.n_steps == 31
        time.sleep(0.05)
        shutil.copy(rollouts[0] / "rollout_12.npz", latest / "rollout_000007.npz")  # a later checkpoint's
        viewer.view.refresh()
        assert viewer.view.latest.path.name == "rollout_000007.npz" and "rollouts/latest/rollout_000007.npz" in viewer.view.latest.text.content
    finally:
        viewer.close()
        log.close()
    with pytest.raises(RecordingError, match="no metrics.csv"):
        RunViewer(tmp_path / "eval", port=0)


def test_online_labelling_follows_a_run_newest_first_and_the_run_reads_each_mark(rollouts, tmp_path):
    """Online (§2.4.3): the run writes its rollouts to RUN/rollouts/live (LiveRollouts, from Q_roll); the viewer shows
    the newest unseen one, waits when none is left, and picks up the next one the run writes; the run's
    MistakeSampling reads each mark from RUN/labels.jsonl and queues the marked state first."""
    from tamp_ocp.schema import Part2Config
    from tamp_ocp.workers import PriorityQueue
    from tamp_ocp.workers.labels import LabelFile
    from tamp_ocp.workers.part2 import LIVE, LiveRollouts, MistakeSampling, PolicyRollout, RolloutQueue
    from viz.labelling import read_rollout

    folder, domain = rollouts
    saved = [read_rollout(folder / f"rollout_{s}.npz") for s in (11, 12, 13)]
    q_roll, live = RolloutQueue(2), tmp_path / "rollouts" / LIVE
    feed = LiveRollouts(domain, q_roll, live, keep=2)
    for number, (c, goal, ok, _) in enumerate(saved[:2]):
        q_roll.push(PolicyRollout(c, np.zeros((len(c), 1), np.float32), goal, ok, number))
    assert feed.step() == 2 and sorted(f.name for f in live.iterdir()) == ["rollout_000000.npz", "rollout_000001.npz"]
    run_side = MistakeSampling(domain, LabelFile(tmp_path / "labels.jsonl"), q_prob := PriorityQueue("Q_prob"), Part2Config("online"))
    lab = Labeller(live, tmp_path / "labels.jsonl", port=0, follow=True)
    try:
        assert lab.path.name == "rollout_000001.npz"  # the newest first
        lab.press("right"), lab.press("space")  # a mistake in the segment from step 6
        assert lab.path.name == "rollout_000000.npz"
        lab.press("u")
        assert lab.cursor is None and "waiting" in lab.status.content
        c, goal, ok, _ = saved[2]
        q_roll.push(PolicyRollout(c, np.zeros((len(c), 1), np.float32), goal, ok, 2))
        feed.step()  # the run writes its next rollout, and drops the oldest file
        assert sorted(f.name for f in live.iterdir()) == ["rollout_000001.npz", "rollout_000002.npz"]
        for _ in range(50):
            if lab.cursor is not None:
                break
            time.sleep(0.1)
        assert lab.path.name == "rollout_000002.npz"  # picked up while waiting
    finally:
        lab.close()
    run_side.step()
    rows = run_side.labels.rows
    assert [(r["rollout"], r["t"], r["label"]) for r in rows] == [("rollout_000001.npz", 6, "during"), ("rollout_000001.npz", 0, "after"),
                                                                  ("rollout_000000.npz", 0, "uncertain")]
    assert len(run_side.obs) == 2 and run_side.labelled_pushes == 2 and len(q_prob) == 2
    sim = domain.make_sim()
    first = q_prob.pop()
    assert first.origin == "labelled" and np.allclose(domain.configuration(sim, domain.reset(sim, first.problem)), saved[1][0][6])


def test_a_shipped_model_plays_its_policy_alone_on_the_problem_asked_for(tmp_path):
    """``python -m viz models/robosuite_1obj.pt --seed S``: the model's own training overrides choose the domain; the
    episode succeeded, and the cereal box the viewer draws at its last step lies inside its bin compartment."""
    from tamp_ocp.domains.robosuite.layout import BIN_SIZE, compartment_centre
    from viz.policy import policy_recording

    rec = policy_recording(Path(__file__).resolve().parents[1] / "models" / "robosuite_1obj.pt", seed=1000001)
    assert rec.domain == "robosuite" and rec.n_objects == 1 and rec.objects == ["cereal"] and rec.success and 20 < rec.n_steps <= 300
    offset = np.abs(rec.scene[-1, :2] - compartment_centre("cereal")[:2])
    assert np.all(offset <= BIN_SIZE[:2] / 4), offset  # a compartment is a quarter of the bin's table
    assert np.abs(rec.scene[0, :2] - compartment_centre("cereal")[:2]).max() > BIN_SIZE[0] / 4  # it started elsewhere
    viewer = Viewer(rec, port=0)
    try:
        assert urllib.request.urlopen(viewer.url, timeout=10).status == 200
    finally:
        viewer.close()
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(RecordingError, match="not a torch checkpoint"):
        policy_recording(bad)


def test_the_scripted_labeller_labels_a_folder_of_saved_rollouts_for_part2_offline(rollouts, tmp_path):
    """``python -m tamp_ocp.workers.labels DIR --out FILE``: the scripted person over saved rollouts: the knocked one is
    marked where its segment holds the first mistake, the others are 'uncertain'; part2=offline plans the marked states."""
    from tamp_ocp.schema import Part2Config
    from tamp_ocp.workers import labelled_problems
    from tamp_ocp.workers.labels import main as label_main
    from tamp_ocp.workers.labels import read_rollout_file, write_rollout_file

    folder, domain = rollouts
    saved = tmp_path / "rollouts"
    for seed in (11, 12):
        c, goal, ok, _ = read_rollout_file(folder / f"rollout_{seed}.npz")
        if seed == 11:  # from step 21 on, the object slides 0.1 m a step, unheld: past 0.35 m at step 24
            c = c.copy()
            c[20:, 4:6] += np.linspace(0.0, 1.0, 11)[:, None] * [1.0, 0.0]
            knocked = c
        write_rollout_file(saved / f"rollout_{seed}.npz", domain, c, goal, ok, seed)
    assert label_main([str(saved), "--out", str(tmp_path / "labels.jsonl"), "--threshold", "0.35"]) == 0
    rows = [json.loads(line) for line in (tmp_path / "labels.jsonl").read_text().splitlines()]
    marked = [(r["rollout"], r["t"], r["label"]) for r in rows]
    assert marked == [("rollout_11.npz", 18, "during"), ("rollout_11.npz", 12, "after"), ("rollout_11.npz", 6, "after"),
                      ("rollout_11.npz", 0, "after"), ("rollout_12.npz", 0, "uncertain")]  # 18 ≤ 24 < 30, by hand
    problems = labelled_problems(domain, Part2Config("offline", str(tmp_path / "labels.jsonl")))
    sim = domain.make_sim()
    assert len(problems) == 4 and np.allclose(domain.configuration(sim, domain.reset(sim, problems[0])), knocked[18])
