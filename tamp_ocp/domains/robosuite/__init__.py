"""robosuite PickPlace with the Sawyer (DESIGN.md §4): 1–4 of cereal, milk, bread and can go from bin1 to
their compartments of bin2 under joint-velocity control.

:class:`RobosuiteDomain` gives the TAMP expert what :class:`~tamp_ocp.domains.pick2d.Pick2DDomain` gives:
the symbolic domain, the problem sampler, the simulator, each action's OCP, execution, post-condition checks
and the success test, which is robosuite's own ``_check_success()`` (for 2 or 3 objects, its
``objects_in_bins`` of the active ones, since PickPlace has no such mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp_ocp.domains.robosuite.actions import PlanningScene, RobosuiteOcpParams, build_ocp, controls
from tamp_ocp.domains.robosuite.kinematic import KinematicRollout
from tamp_ocp.domains.robosuite.layout import BIN_FLOOR_TOP, BIN_OF, OBJECTS, check_objects, compartment_centre
from tamp_ocp.domains.robosuite.observation import FINE_TRANSLATION_SCALE, TRANSLATION_SCALE, observation, observation_scale, observation_slices
from tamp_ocp.domains.robosuite.sampler import RobosuiteProblem, sample_problem
from tamp_ocp.domains.robosuite.sim import RobosuiteSim, RobosuiteState
from tamp_ocp.domains.robosuite.symbolic import holding, make_domain, task_problem
from tamp_ocp.domains.tracking import track
from tamp_ocp.robot.sawyer import build_sawyer_robot
from tamp_ocp.schema import RobosuiteConfig, options_of
from tamp_ocp.task import Atom, GroundAction, check_literals, evaluate_state, ground_literals


@dataclass
class RobosuiteDomain(RobosuiteConfig):
    """PickPlace with the options of :class:`~tamp_ocp.schema.RobosuiteConfig`: ``objects`` active (default: the
    first ``n_objects`` of cereal, milk, bread, can), ``ocp`` the actions' OCP parameters or overrides of them."""

    def __post_init__(self):
        super().__post_init__()
        self.names = check_objects(self.objects, self.n_objects)
        self.n_objects = len(self.names)
        if not isinstance(self.ocp, RobosuiteOcpParams):
            self.ocp = options_of(RobosuiteOcpParams, self.ocp, "domain.ocp")
        self.robot = build_sawyer_robot()
        self.symbolic = make_domain(self.ready_yaw)
        self._scene: PlanningScene | None = None
        self._replay_sim: RobosuiteSim | None = None  # held_objects and object_travel read recorded states in it

    @property
    def observation_size(self) -> int:
        return max(s.stop for s in observation_slices(self.n_objects).values())

    # -- problems and simulation ----------------------------------------------------------------------
    def sample_problem(self, rng) -> RobosuiteProblem:
        return sample_problem(self.names, rng)

    def make_sim(self) -> RobosuiteSim:
        sim = RobosuiteSim(self.names)
        if self._scene is None:
            self._scene = PlanningScene(sim.bin_boxes())
        return sim

    def reset(self, sim: RobosuiteSim, problem: RobosuiteProblem) -> RobosuiteState:
        if problem.sim_state is not None:
            return sim.reset_to(problem.sim_state)
        return sim.reset(problem.robot_q, problem.positions, problem.yaws)

    def observe_state(self, state: RobosuiteState) -> np.ndarray:
        return observation(state)

    # -- symbolic -------------------------------------------------------------------------------------
    def symbol_objects(self) -> dict[str, str]:
        return {n: "obj" for n in self.names}

    def symbolic_state(self, state: RobosuiteState, facts=()) -> frozenset:
        return evaluate_state(self.symbolic, self.symbol_objects(), state, facts)

    def task_problem(self, state: RobosuiteState, facts=()):
        return task_problem(self.symbolic, self.names, self.symbolic_state(state, facts))

    def order_plan(self, configuration: np.ndarray, problem, plan: list[GroundAction]) -> list[GroundAction]:
        """The task planner's ``plan`` as it is (pick2d may reorder its objects; see its ``plan_order``)."""
        return plan

    def failed_post(self, action: GroundAction, state: RobosuiteState) -> list:
        return check_literals(self.symbolic, ground_literals(self.symbolic, action, "post"), state)

    def failed_pre(self, action: GroundAction, state: RobosuiteState) -> list:
        return check_literals(self.symbolic, ground_literals(self.symbolic, action, "pre"), state)

    def failure_facts(self, action: GroundAction, state: RobosuiteState, error: Exception | None = None) -> set[Atom]:
        """No geometric facts are discovered here: objects start apart in bin1, so a failed refinement is
        retried from the new state after replanning."""
        return set()

    # -- motion ---------------------------------------------------------------------------------------
    def build_ocp(self, action: GroundAction, state: RobosuiteState):
        """(TrajectoryProblem, cold initial guess) with knots ``ocp.knot_steps`` control steps apart."""
        if self._scene is None:
            raise RuntimeError("make_sim() first: the planning scene reads the bins from the simulator")
        return build_ocp(action, state, self.robot, self._scene, self.control_dt, self.ocp)

    def execute(self, sim: RobosuiteSim, xs: np.ndarray, record: bool = True, action: GroundAction | None = None, noise=None,
                on_step=None):
        """Track the knots ``xs`` (T + 1, 8) with joint velocities, ``ocp.knot_steps`` control steps per knot,
        perturbed by ``noise`` if given, each state read shown to ``on_step`` (see
        :func:`~tamp_ocp.domains.tracking.track`)."""

        def control(xs, state, k, s):
            return controls(xs, state.robot, k, s, self.ocp, sim.dt, sim.velocity_scale)

        return track(self, sim, xs, control, lambda record: sim.state(), self.ocp.knot_steps, record, action, noise, on_step)

    def rollout_predictor(self, sim: RobosuiteSim, state: RobosuiteState):
        """``step(state, u) -> state`` of a policy rollout from ``state`` on the Pinocchio model (the object held
        at ``state`` follows the grip site; :mod:`~tamp_ocp.domains.robosuite.kinematic`), or None with
        ``policy_rollout=simulator`` (the rollout then steps MuJoCo)."""
        if self.policy_rollout == "simulator":
            return None
        held = next((i for i, n in enumerate(self.names) if holding(state, n)), None)
        return KinematicRollout(self.robot, state, held, sim.dt, sim.velocity_scale).step

    # -- learning -------------------------------------------------------------------------------------
    ACTIONS = ("moveto", "grasp", "moveholding", "putdown")

    def policy_spec(self) -> dict:
        """Heads: action (4), object (n); every action uses the object head; stage 1 selects the gripper →
        object translation (moveto, grasp) or the gripper → compartment translation (moveholding, putdown), which
        stage 2 sees at 0.3 m and, through a tanh, at 3 cm; stage 2 does not see the last gripper command."""
        sl = observation_slices(self.n_objects)
        to_obj = ((1.0, sl["grip_to_obj"].start, "object", 3),)
        to_bin = ((1.0, sl["grip_to_bin"].start, "object", 3),)
        return {"obs_dim": self.observation_size, "control_dim": 8, "actions": self.ACTIONS,
                "heads": {"action": 4, "object": self.n_objects}, "uses": {a: ("object",) for a in self.ACTIONS},
                "selection": {"moveto": to_obj, "grasp": to_obj, "moveholding": to_bin, "putdown": to_bin}, "param_dim": 3,
                "obs_scale": observation_scale(self.n_objects).tolist(), "param_scale": TRANSLATION_SCALE,
                "param_fine_scale": FINE_TRANSLATION_SCALE, "motion_masked_obs": (sl["gripper"].start,)}

    def action_labels(self, action: str) -> dict[str, int]:
        """'grasp(cereal)' → {'action': 1, 'object': index of cereal among the active objects}."""
        name, arg = action.rstrip(")").split("(")
        return {"action": self.ACTIONS.index(name), "object": self.names.index(arg.strip())}

    def ground_action(self, labels: dict[str, int]) -> GroundAction:
        return GroundAction(self.ACTIONS[int(labels["action"])], (self.names[int(labels["object"])],))

    # the SQP would polish 7-DOF trajectories for dozens of iterations after they are feasible and smooth
    solver_defaults = {"improve_tolerance": 1e-3}
    goal_choices = len(OBJECTS)  # a goal entry is the object's bin
    separate_motion_nets = True  # Appendix A: one stage-2 network per action
    gripper_dof = 7
    deviation_weights = (1.0,) * 7 + (0.0,)

    @property
    def steps_per_knot(self) -> int:
        return self.ocp.knot_steps

    def control_limits(self) -> np.ndarray:
        return np.ones(8)

    def read_state(self, sim: RobosuiteSim) -> RobosuiteState:
        return sim.state()

    def goal(self, state: RobosuiteState) -> np.ndarray:
        return np.array([BIN_OF[n] for n in state.names])

    def configuration_size(self, sim: RobosuiteSim) -> int:
        return len(sim.full_state())

    def configuration(self, sim: RobosuiteSim, state: RobosuiteState) -> np.ndarray:
        """The whole MuJoCo state (qpos, qvel) and the gripper command: a visited state, objects in the
        gripper or tipped over included, becomes a problem exactly."""
        return sim.full_state()

    def problem_from_configuration(self, configuration: np.ndarray, goal: np.ndarray) -> RobosuiteProblem:
        return RobosuiteProblem(self.names, np.zeros(7), np.zeros((self.n_objects, 2)), np.zeros(self.n_objects),
                                sim_state=np.asarray(configuration, float))

    def goal_distances(self, state: RobosuiteState) -> np.ndarray:
        """Distance (m) from each object to the point 5 cm above the floor of its compartment."""
        goals = np.array([np.r_[compartment_centre(n), BIN_FLOOR_TOP + 0.05] for n in state.names])
        return np.linalg.norm(state.objects[:, :3] - goals, axis=1)

    def state_summary(self, state: RobosuiteState) -> dict:
        """What result.json reports of the final state: object poses, robosuite's per-object
        ``objects_in_bins`` and its ``_check_success()``."""
        return {"objects": list(self.names), "final_object_positions": np.asarray(state.objects[:, :3]).tolist(),
                "objects_in_bins": [bool(b) for b in state.in_bin], "check_success": bool(state.success)}

    def scene_pose(self, state: RobosuiteState) -> np.ndarray:
        """(7n + 2,) what a viewer needs beside the robot's configuration to draw ``state``: each active object's
        position (m) and quaternion (w, x, y, z), then the two finger slide positions (m)."""
        return np.r_[np.ravel(state.objects), state.fingers].astype(float)

    def replay(self, configurations: np.ndarray) -> list[RobosuiteState]:
        """The state of each :meth:`configuration` row (T, C), set in a simulator kept for replays (no reset between
        rows: reading recorded states, not starting episodes)."""
        if self._replay_sim is None:
            self._replay_sim = self.make_sim()
        return [self._replay_sim.set_full_state(np.asarray(c, float)) for c in np.atleast_2d(configurations)]

    def object_travel(self, configurations: np.ndarray) -> np.ndarray:
        """(T − 1, n) distance (m) each object's centre moved from one :meth:`configuration` row to the next."""
        centres = np.array([s.objects[:, :3] for s in self.replay(configurations)])
        return np.linalg.norm(np.diff(centres, axis=0), axis=2)

    def held_objects(self, configurations: np.ndarray) -> np.ndarray:
        """(T, n) bool: object i held at row t of :meth:`configuration` rows (T, C), the ``holding`` predicate."""
        return np.array([[holding(s, o) for o in self.names] for s in self.replay(configurations)], dtype=bool)

    def success(self, state: RobosuiteState) -> bool:
        """robosuite's ``_check_success()`` (1 or 4 objects), else every active object in its bin."""
        if self.n_objects in (1, len(OBJECTS)):
            return bool(state.success)
        return bool(np.all(state.in_bin))


__all__ = ["RobosuiteDomain", "RobosuiteSim", "RobosuiteState", "RobosuiteProblem", "RobosuiteOcpParams", "OBJECTS", "BIN_OF",
           "sample_problem", "observation", "observation_slices", "make_domain"]
