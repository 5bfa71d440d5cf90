"""TorchRL environment over a domain's simulator (``_reset``/``_step`` contracts; specs pass
``check_env_specs``); the same class serves pick2d and robosuite through the domain's interface.

Keys: ``observation`` (obs_dim,) float32 — the observation of the report; ``goal`` (n,) int64 — each object's
target (pick2d) or bin (robosuite); ``symbolic`` (n_atoms,) bool — the truth of every ground atom of the
symbolic state in the order of ``env.atoms`` (for the structured-rollout checks); ``goal_atoms`` (n_atoms,) bool —
the atoms the goal needs true, in the same order (set at reset); ``configuration`` — the domain's flat description
of the state (``domain.configuration``), from which ``domain.problem_from_configuration`` rebuilds it as a new
problem; ``step`` () int64; ``action`` — the domain's controls (pick2d: x, y velocity, yaw rate, gripper; robosuite:
7 joint velocities scaled to [−1, 1] and the gripper).
Reward: the decrease of the summed object–goal distance; ``terminated`` when the domain's success test holds,
``truncated`` after ``max_steps``. An action that is not finite (a policy's NaN) is refused: the simulator does not
step, the episode ends ``truncated`` where it is, and ``refused_steps`` counts it. A step on which the simulator
diverges (:class:`~tamp_ocp.errors.SimulationUnstable`) ends the episode ``truncated`` on the last good observation,
counted by ``unstable_steps``.
"""

from __future__ import annotations

import logging
from itertools import product

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from tamp_ocp.errors import SimulationUnstable
from tamp_ocp.task import Atom

_LOG = logging.getLogger(__name__)


class DomainEnv(EnvBase):
    def __init__(self, domain, max_steps: int = 200, seed: int = 0, problems=None, device="cpu"):
        super().__init__(device=device, batch_size=[])
        self.domain, self.max_steps = domain, max_steps
        self.sim = domain.make_sim()
        self.problems = list(problems) if problems is not None else None
        self._rng = np.random.default_rng(seed)
        self._problem_index = 0
        objects = domain.symbol_objects()
        by_type: dict[str, list[str]] = {}
        for o, t in objects.items():
            by_type.setdefault(t, []).append(o)
        self.atoms = [Atom(p.name, args) for p in domain.symbolic.predicates.values() if not p.discovered
                      for args in product(*[by_type[t] for _, t in p.params])]
        n, d = domain.n_objects, domain.observation_size
        lim = torch.tensor(domain.control_limits(), dtype=torch.float32)
        self.observation_spec = Composite(
            observation=Unbounded(shape=(d,), dtype=torch.float32),
            goal=Categorical(n=domain.goal_choices, shape=(n,), dtype=torch.int64),
            symbolic=Binary(n=len(self.atoms), shape=(len(self.atoms),), dtype=torch.bool),
            goal_atoms=Binary(n=len(self.atoms), shape=(len(self.atoms),), dtype=torch.bool),
            configuration=Unbounded(shape=(domain.configuration_size(self.sim),), dtype=torch.float64),
            step=Unbounded(shape=(), dtype=torch.int64))
        self.action_spec = Bounded(low=-lim, high=lim, shape=lim.shape, dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        flag = lambda: Categorical(n=2, shape=(1,), dtype=torch.bool)  # noqa: E731
        self.full_done_spec = Composite(done=flag(), terminated=flag(), truncated=flag())
        self.state = None
        self.steps = 0
        self.refused_steps = 0  # non-finite actions refused (the simulator never saw them)
        self.unstable_steps = 0  # steps on which the simulator diverged (SimulationUnstable); each ended its episode
        self._last_out = None  # the last observation: an unstable step ends the episode on it
        self._goal_atoms = torch.zeros(len(self.atoms), dtype=torch.bool)

    def _observe(self) -> dict:
        self.state = self.domain.read_state(self.sim)
        sym = self.domain.symbolic_state(self.state)
        return {"observation": torch.as_tensor(self.domain.observe_state(self.state)),
                "goal": torch.as_tensor(self.domain.goal(self.state), dtype=torch.int64),
                "symbolic": torch.tensor([a in sym for a in self.atoms], dtype=torch.bool),
                "goal_atoms": self._goal_atoms.clone(),
                "configuration": torch.as_tensor(self.domain.configuration(self.sim, self.state), dtype=torch.float64),
                "step": torch.tensor(self.steps, dtype=torch.int64)}

    def _distance(self) -> float:
        return float(np.sum(self.domain.goal_distances(self.state)))

    def next_problem(self):
        if self.problems:
            p = self.problems[self._problem_index % len(self.problems)]
            self._problem_index += 1
            return p
        return self.domain.sample_problem(int(self._rng.integers(2**31)))

    def _reset(self, tensordict=None, **kwargs) -> TensorDict:
        problem = self.next_problem()
        self.problem = problem
        self.domain.reset(self.sim, problem)
        self.steps = 0
        out = self._observe()
        goal = {lit.atom for lit in self.domain.task_problem(self.state).goal if lit.positive}
        self._goal_atoms = out["goal_atoms"] = torch.tensor([a in goal for a in self.atoms], dtype=torch.bool)
        self._last_out = out
        false = torch.zeros(1, dtype=torch.bool)
        return TensorDict({**out, "done": false.clone(), "terminated": false.clone(), "truncated": false.clone()}, batch_size=[])

    def _step(self, tensordict: TensorDict) -> TensorDict:
        before = self._distance()
        u = tensordict["action"].detach().cpu().numpy().astype(float)
        refused, unstable = not np.all(np.isfinite(u)), False
        if refused:
            self.refused_steps += 1  # MuJoCo would integrate the NaN into the state: the episode ends here instead
        else:
            u = np.clip(u, self.action_spec.space.low.numpy(), self.action_spec.space.high.numpy())
            try:
                self.sim.step(u)
            except SimulationUnstable as e:
                self.unstable_steps += 1  # the state is MuJoCo's reset (or NaN), not the episode's: it ends on the last good one
                unstable = True
                _LOG.warning("episode ended: %s", e)
        self.steps += 1
        out = {**self._last_out, "step": torch.tensor(self.steps, dtype=torch.int64)} if unstable else self._observe()
        self._last_out = out
        success = self.domain.success(self.state) and not (refused or unstable)
        truncated = (self.steps >= self.max_steps or refused or unstable) and not success
        return TensorDict({**out, "reward": torch.tensor([before - self._distance()], dtype=torch.float32),
                           "done": torch.tensor([success or truncated]), "terminated": torch.tensor([success]),
                           "truncated": torch.tensor([truncated])}, batch_size=[])

    def _set_seed(self, seed: int | None):
        self._rng = np.random.default_rng(seed)
        return seed
