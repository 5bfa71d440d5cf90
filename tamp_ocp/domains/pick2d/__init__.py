"""pick2d: the 2D pick-place domain of the report in dm_control (DESIGN.md §4).

:class:`Pick2DDomain` gathers what the TAMP expert needs: the symbolic domain, the problem sampler, the
simulator, each action's OCP, execution, post-condition checks, failure facts and the success test.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tamp_ocp.domains.pick2d.actions import Pick2DOcpParams, build_ocp, controls, detour_inits, moving_knots
from tamp_ocp.domains.pick2d.layout import MAX_OBJECTS, N_TARGETS, TARGETS, Pick2DLayout
from tamp_ocp.domains.pick2d.observation import (
    DISPLACEMENT_SCALE,
    FINE_DISPLACEMENT_SCALE,
    observation,
    observation_fine_scale,
    observation_scale,
    observation_slices,
)
from tamp_ocp.domains.pick2d.plan_order import order_by_unblocked_legs
from tamp_ocp.domains.pick2d.sampler import Pick2DProblem, check_n_objects, sample_problem
from tamp_ocp.domains.pick2d.sim import Pick2DSim, Pick2DState, build_scene
from tamp_ocp.domains.pick2d.symbolic import GRASP_MARGIN, IN_GRIPPER_HALF_DEPTH, IN_GRIPPER_HALF_WIDTH, make_domain, obj_index, task_problem
from tamp_ocp.domains.tracking import track
from tamp_ocp.errors import OcpInfeasible
from tamp_ocp.robot import build_planar_gripper_robot
from tamp_ocp.schema import Pick2DConfig, options_of
from tamp_ocp.task import Atom, GroundAction, check_literals, evaluate_state, ground_literals


@dataclass
class Pick2DDomain(Pick2DConfig):
    """pick2d with the options of :class:`~tamp_ocp.schema.Pick2DConfig` (``n_objects`` objects, ``control_dt`` the
    knot spacing and control period in s, ``ocp`` the actions' OCP parameters or overrides of them, the gripper's
    execution and the plans' object order), and what tests and benchmarks may set besides: a camera image size,
    the layout and per-action minimum horizons."""

    image_size: int = 0
    layout: Pick2DLayout = field(default_factory=Pick2DLayout)
    horizons: dict[str, int] | None = None  # per-action minimum knots; default: the schemas' (20 / 20 / 7)

    def __post_init__(self):
        super().__post_init__()
        self.n_objects = check_n_objects(self.n_objects)
        self.robot = build_planar_gripper_robot(self.layout.robot)
        self.symbolic = make_domain()
        if not isinstance(self.ocp, Pick2DOcpParams):
            self.ocp = options_of(Pick2DOcpParams, self.ocp, "domain.ocp")
        for name in self.horizons or {}:
            self.symbolic.action(name)  # unknown action names raise ConfigError listing the actions

    @property
    def observation_size(self) -> int:
        return max(s.stop for s in observation_slices(self.n_objects).values())

    # -- problems and simulation ----------------------------------------------------------------------
    def sample_problem(self, rng) -> Pick2DProblem:
        return sample_problem(self.n_objects, rng, self.layout)

    def make_sim(self) -> Pick2DSim:
        return Pick2DSim(self.n_objects, self.layout, self.control_dt, self.image_size)

    def reset(self, sim: Pick2DSim, problem: Pick2DProblem) -> Pick2DState:
        return sim.reset(problem.robot_q, problem.objects, problem.goal)

    def observe_state(self, state: Pick2DState) -> np.ndarray:
        """Observation (obs_dim,) of a state read with LIDAR."""
        return observation(state)

    # -- symbolic -------------------------------------------------------------------------------------
    def symbol_objects(self) -> dict[str, str]:
        return {**{f"obj{i}": "obj" for i in range(self.n_objects)}, **{f"targ{j}": "targ" for j in range(N_TARGETS)}}

    def symbolic_state(self, state: Pick2DState, facts=()) -> frozenset:
        return evaluate_state(self.symbolic, self.symbol_objects(), state, facts)

    def task_problem(self, state: Pick2DState, facts=()):
        return task_problem(self.symbolic, self.symbolic_state(state, facts), state.goal, N_TARGETS)

    def order_plan(self, configuration: np.ndarray, problem, plan: list[GroundAction]) -> list[GroundAction]:
        """The task planner's ``plan`` for ``problem``, from the state of :meth:`configuration` row ``configuration``
        (4 + 2n,), in the order of ``plan_order`` (see plan_order.py)."""
        if self.plan_order == "planner":
            return plan
        c = np.asarray(configuration, float)
        return order_by_unblocked_legs(problem, plan, c[:2], self._object_positions(c[None])[0])

    def failed_post(self, action: GroundAction, state: Pick2DState) -> list:
        return check_literals(self.symbolic, ground_literals(self.symbolic, action, "post"), state)

    def failed_pre(self, action: GroundAction, state: Pick2DState) -> list:
        return check_literals(self.symbolic, ground_literals(self.symbolic, action, "pre"), state)

    def failure_facts(self, action: GroundAction, state: Pick2DState, error: Exception | None = None) -> set[Atom]:
        """Geometric facts a failed refinement reveals: the object nearest to the failing collision, or nearest
        to the grasp target, obstructs the grasp (report §1.3.3). Only grasps can be obstructed here."""
        if action.name != "moveto_and_grasp" or self.n_objects < 2:
            return set()
        o = action.args[0]
        culprit = None
        if isinstance(error, OcpInfeasible) and error.solution is not None:
            culprit = error.solution.worst_obstacle or None
        if culprit is None or culprit == o or not culprit.startswith("obj"):
            others = [j for j in range(self.n_objects) if f"obj{j}" != o]
            po = state.objects[obj_index(o)]
            culprit = f"obj{min(others, key=lambda j: np.linalg.norm(state.objects[j] - po))}"
        return {Atom("obstructs", (culprit, o)), Atom("blocked", (o,))}

    # -- motion ---------------------------------------------------------------------------------------
    def build_ocp(self, action: GroundAction, state: Pick2DState):
        """(TrajectoryProblem, cold initial guess)."""
        horizon = (self.horizons or {}).get(action.name, self.symbolic.action(action.name).horizon)
        return build_ocp(action, state, self.robot, self.control_dt, self.ocp, horizon)

    def retry_inits(self, action: GroundAction, state: Pick2DState, problem, init: np.ndarray, error: OcpInfeasible) -> list[np.ndarray]:
        """Further initial guesses after a failed solve: detours on both sides of the obstacle of the worst
        collision."""
        name = error.solution.worst_obstacle if error.solution is not None else ""
        if not name.startswith("obj"):
            return []
        clearance = self.layout.object_radius + self.layout.robot.body_radius + self.layout.robot.finger_length + 0.3
        return detour_inits(init, moving_knots(action, problem.horizon, self.ocp), state.objects[obj_index(name)], clearance)

    def execute(self, sim: Pick2DSim, xs: np.ndarray, record: bool = True, action: GroundAction | None = None, noise=None,
                on_step=None):
        """Track the knots ``xs`` (T + 1, 4), one control step per knot, perturbed by ``noise`` if given, each
        state read shown to ``on_step`` (see :func:`~tamp_ocp.domains.tracking.track`)."""
        p = self.layout.robot

        def control(xs, state, k, s):
            return controls(xs, state.robot, k, self.control_dt, self.robot, p.gripper_open, p.gripper_closed)

        return track(self, sim, xs, control, lambda record: sim.state(with_lidar=record), 1, record, action, noise, on_step)

    # -- learning ----------------------------------------------------------------------------------
    ACTIONS = ("moveto_and_grasp", "transfer", "place_and_retreat")

    def policy_spec(self) -> dict:
        """Plain-data description for :class:`tamp_ocp.policy.PolicySpec`: heads (action 3, object n, target 8;
        the target head has a row per object, so the target is read for the chosen object), which heads each action
        uses, stage 1 as affine selections of the observation, the scales of the observation and of the parameters
        (m), the task net's fine entries (``observation_fine_scale``), where the heading is (planar controls in the
        robot frame), and the gripper command as a binary control (``binary_gripper``)."""
        sl = observation_slices(self.n_objects)
        g_obj, g_targ = sl["grip_to_obj"].start, sl["grip_to_targ"].start
        to_object = ((1.0, g_obj, "object", 2),)
        object_to_target = ((1.0, g_targ, "target", 2), (-1.0, g_obj, "object", 2))
        return {"obs_dim": self.observation_size, "control_dim": 4, "actions": self.ACTIONS,
                "heads": {"action": 3, "object": self.n_objects, "target": N_TARGETS},
                "uses": {"moveto_and_grasp": ("object",), "transfer": ("object", "target"), "place_and_retreat": ("object", "target")},
                "selection": {"moveto_and_grasp": to_object, "transfer": object_to_target, "place_and_retreat": object_to_target},
                "obs_scale": observation_scale(self.n_objects).tolist(), "param_scale": DISPLACEMENT_SCALE,
                "heading_index": sl["heading"].start, "conditioned": {"target": "object"}, "param_fine_scale": FINE_DISPLACEMENT_SCALE,
                "obs_fine_scale": observation_fine_scale(self.n_objects).tolist(), "binary_controls": (self.gripper_dof,) if self.binary_gripper else ()}

    def action_labels(self, action: str) -> dict[str, int]:
        """'transfer(obj1, targ4)' → {'action': 1, 'object': 1, 'target': 4} (unused heads get 0)."""
        name, args = action.rstrip(")").split("(")
        args = [a.strip() for a in args.split(",") if a.strip()]
        labels = {"action": self.ACTIONS.index(name), "object": 0, "target": 0}
        for a in args:
            labels["object" if a.startswith("obj") else "target"] = int(a[3:] if a.startswith("obj") else a[4:])
        return labels

    def ground_action(self, labels: dict[str, int]) -> GroundAction:
        """{'action': 1, 'object': 1, 'target': 4} → transfer(obj1, targ4) (the heads the action uses only)."""
        name = self.ACTIONS[int(labels["action"])]
        args = [f"obj{int(labels['object'])}"] + ([f"targ{int(labels['target'])}"] if name != "moveto_and_grasp" else [])
        return GroundAction(name, tuple(args))

    def problem_from_configuration(self, configuration: np.ndarray, goal: np.ndarray) -> Pick2DProblem:
        """A visited state (robot x, y, yaw, opening; objects) as a new problem."""
        return Pick2DProblem(np.asarray(configuration[:4], float), np.asarray(configuration[4:], float).reshape(-1, 2), np.asarray(goal, int))

    solver_defaults = {}  # SQP options this domain needs beyond conf/ocp (none)
    goal_choices = N_TARGETS  # values a goal entry takes (a target per object)
    separate_motion_nets = False  # Appendix A: one stage-2 network conditioned on the action
    steps_per_knot = 1  # control steps per OCP knot
    gripper_dof = 3
    deviation_weights = (1.0, 1.0, 0.3, 0.0)  # Dragan-norm weights of the policy-deviation cost (gripper excluded)

    def control_limits(self) -> np.ndarray:
        """|u| bounds (4,): x, y velocity (m/s), yaw rate (rad/s), gripper command."""
        return np.r_[self.robot.velocity_limit[:3], 1.0]

    def read_state(self, sim: Pick2DSim) -> Pick2DState:
        return sim.state(with_lidar=True)

    def goal(self, state: Pick2DState) -> np.ndarray:
        return np.asarray(state.goal)

    def configuration_size(self, sim: Pick2DSim) -> int:
        return 4 + 2 * self.n_objects

    def configuration(self, sim: Pick2DSim, state: Pick2DState) -> np.ndarray:
        """Robot x, y, yaw, opening and the object positions: all a pick2d problem needs."""
        return np.r_[state.robot, state.objects.ravel()]

    def goal_distances(self, state: Pick2DState) -> np.ndarray:
        return np.linalg.norm(state.objects - state.targets[state.goal], axis=1)

    def pushed_distance(self, configurations: np.ndarray) -> float:
        """Object travel (m, summed over objects and steps) while the fingers are open, over an episode's
        :meth:`configuration` rows (T, 4 + 2n): how far the robot shoved objects it did not hold. A held object
        has the fingers closed on it; a step counts as open when the opening exceeds 80 % of ``gripper_open``."""
        c = np.asarray(configurations, float)
        is_open = c[:, self.gripper_dof] > 0.8 * self.layout.robot.gripper_open
        return float(self.object_travel(c)[is_open[:-1] & is_open[1:]].sum())

    def _object_positions(self, c: np.ndarray) -> np.ndarray:
        """(T, n, 2) object positions (m) of :meth:`configuration` rows (T, 4 + 2n)."""
        return c[:, self.robot.nq:].reshape(len(c), -1, 2)

    def object_travel(self, c: np.ndarray) -> np.ndarray:
        """(T − 1, n) distance (m) each object moved from one :meth:`configuration` row to the next."""
        return np.linalg.norm(np.diff(self._object_positions(c), axis=0), axis=2)

    def held_objects(self, configurations: np.ndarray) -> np.ndarray:
        """(T, n) bool: object i held at row t of :meth:`configuration` rows (T, 4 + 2n), the ``holding`` predicate's
        test (centre in the box between the fingers, fingers closed to within the grasp margin of its radius)."""
        c = np.atleast_2d(np.asarray(configurations, float))
        d = self._object_positions(c) - c[:, None, :2]
        cos, sin = np.cos(c[:, 2])[:, None], np.sin(c[:, 2])[:, None]
        along = cos * d[..., 0] + sin * d[..., 1] - self.layout.robot.grip_offset
        across = -sin * d[..., 0] + cos * d[..., 1]
        closed = c[:, self.gripper_dof] <= self.layout.object_radius + GRASP_MARGIN
        return (np.abs(along) <= IN_GRIPPER_HALF_DEPTH) & (np.abs(across) <= IN_GRIPPER_HALF_WIDTH) & closed[:, None]

    def unheld_distance(self, configurations: np.ndarray) -> float:
        """Travel (m, summed over objects and steps) of every object over the steps at which it is held at neither
        end (:meth:`held_objects`): :meth:`pushed_distance` plus what the robot or the object it carries bulldozes
        with closed fingers (a transfer that drags the other object along)."""
        c = np.asarray(configurations, float)
        held = self.held_objects(c)
        return float(self.object_travel(c)[~held[:-1] & ~held[1:]].sum())

    def state_summary(self, state: Pick2DState) -> dict:
        """What result.json reports of the final state."""
        return {"final_object_positions": np.asarray(state.objects).tolist(),
                "target_positions": np.asarray(state.targets[state.goal]).tolist(), "object_radius": self.layout.object_radius}

    def scene_pose(self, state: Pick2DState) -> np.ndarray:
        """(2n,) what a viewer needs beside the robot's configuration to draw ``state``: each object's (x, y) (m)."""
        return np.ravel(state.objects).astype(float)

    def success(self, state: Pick2DState) -> bool:
        """Every object within its radius of its target: ‖p_obj − p_targ‖₂ ≤ r_obj."""
        return bool(np.all(self.goal_distances(state) <= self.layout.object_radius))


__all__ = ["Pick2DDomain", "Pick2DSim", "Pick2DState", "Pick2DProblem", "Pick2DOcpParams", "Pick2DLayout", "TARGETS",
           "N_TARGETS", "MAX_OBJECTS", "build_scene", "sample_problem", "observation", "observation_slices", "make_domain"]
