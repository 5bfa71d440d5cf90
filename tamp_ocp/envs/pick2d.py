"""TorchRL environment over the pick2d simulator (``_reset``/``_step`` contracts; specs pass
``check_env_specs``).

Keys: ``observation`` (obs_dim,) float32 — the observation of the report; ``goal`` (n,) int64 — each object's
target; ``symbolic`` (n_atoms,) bool — the truth of every ground atom of the symbolic state in the order of
``env.atoms`` (for the structured-rollout checks); ``configuration`` (4 + 2n,) — robot x, y, yaw, opening and
the object positions (to turn a visited state into a new problem); ``step`` () int64; ``action`` (4,) — x, y velocity, yaw rate, gripper command.
Reward: the decrease of the summed object–target distance; ``terminated`` when every object is on its target,
``truncated`` after ``max_steps``.
"""

from __future__ import annotations

from itertools import product

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from tamp_ocp.task import Atom


class Pick2DEnv(EnvBase):
    def __init__(self, domain, max_steps: int = 200, seed: int = 0, problems=None, device="cpu"):
        super().__init__(device=device, batch_size=[])
        self.domain, self.max_steps = domain, max_steps
        self.sim = domain.make_sim()
        self.problems = list(problems) if problems is not None else None
        self._rng = np.random.default_rng(seed)
        self._problem_index = 0
        objects = domain.objects()
        by_type: dict[str, list[str]] = {}
        for o, t in objects.items():
            by_type.setdefault(t, []).append(o)
        self.atoms = [Atom(p.name, args) for p in domain.symbolic.predicates.values() if not p.discovered
                      for args in product(*[by_type[t] for _, t in p.params])]
        n, d = domain.n_objects, domain.observation_size
        lim = torch.tensor(np.r_[domain.robot.velocity_limit[:3], 1.0], dtype=torch.float32)
        self.observation_spec = Composite(
            observation=Unbounded(shape=(d,), dtype=torch.float32),
            goal=Categorical(n=8, shape=(n,), dtype=torch.int64),
            symbolic=Binary(n=len(self.atoms), shape=(len(self.atoms),), dtype=torch.bool),
            configuration=Unbounded(shape=(4 + 2 * n,), dtype=torch.float64),
            step=Unbounded(shape=(), dtype=torch.int64))
        self.action_spec = Bounded(low=-lim, high=lim, shape=(4,), dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        flag = lambda: Categorical(n=2, shape=(1,), dtype=torch.bool)  # noqa: E731
        self.full_done_spec = Composite(done=flag(), terminated=flag(), truncated=flag())
        self.state = None
        self.steps = 0

    def _observe(self) -> dict:
        self.state = self.sim.state(with_lidar=True)
        sym = self.domain.symbolic_state(self.state)
        return {"observation": torch.as_tensor(self.domain.observe_state(self.state)),
                "goal": torch.as_tensor(self.state.goal, dtype=torch.int64),
                "symbolic": torch.tensor([a in sym for a in self.atoms], dtype=torch.bool),
                "configuration": torch.as_tensor(np.r_[self.state.robot, self.state.objects.ravel()], dtype=torch.float64),
                "step": torch.tensor(self.steps, dtype=torch.int64)}

    def _distance(self) -> float:
        s = self.state
        return float(np.linalg.norm(s.objects - s.targets[s.goal], axis=1).sum())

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
        false = torch.zeros(1, dtype=torch.bool)
        return TensorDict({**out, "done": false.clone(), "terminated": false.clone(), "truncated": false.clone()}, batch_size=[])

    def _step(self, tensordict: TensorDict) -> TensorDict:
        before = self._distance()
        u = tensordict["action"].detach().cpu().numpy().astype(float)
        u = np.clip(u, self.action_spec.space.low.numpy(), self.action_spec.space.high.numpy())
        self.sim.step(u)
        self.steps += 1
        out = self._observe()
        success = self.domain.success(self.state)
        truncated = self.steps >= self.max_steps and not success
        return TensorDict({**out, "reward": torch.tensor([before - self._distance()], dtype=torch.float32),
                           "done": torch.tensor([success or truncated]), "terminated": torch.tensor([success]),
                           "truncated": torch.tensor([truncated])}, batch_size=[])

    def _set_seed(self, seed: int | None):
        self._rng = np.random.default_rng(seed)
        return seed
