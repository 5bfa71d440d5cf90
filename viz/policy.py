"""A policy file as the viewer's PATH (``python -m viz models/robosuite_1obj.pt --seed 1000003``): the policy alone on one
held-out problem, rolled out in the simulator as ``run.py mode=eval`` runs it, then played like a recorded run.

The domain comes from the training overrides (the experiment and ``domain.*``: a shipped model keeps them, a run's
``checkpoint.pt`` and snapshots have them in the run's ``.hydra``), composed by the project's config, so the episode is
the one ``mode=eval`` would judge."""

from __future__ import annotations

import tempfile
from pathlib import Path

from viz.recording import Recording, RecordingError


def policy_overrides(state: dict, path: Path) -> list[str]:
    """The training overrides that choose the domain (``+experiment=``, ``domain=``, ``domain.*``): those a shipped model
    keeps, else those of the run it is in (``RUN/.hydra/overrides.yaml`` beside ``checkpoint.pt`` or above
    ``snapshots/``)."""
    overrides = state.get("overrides")
    for run in (path.parent, path.parent.parent):
        if overrides is None and (run / ".hydra" / "overrides.yaml").is_file():
            from omegaconf import OmegaConf

            overrides = list(OmegaConf.load(run / ".hydra" / "overrides.yaml"))
    if overrides is None:
        raise RecordingError(f"{path}: no training overrides in this policy file, so its domain is unknown; export it with "
                             f"`python -m tamp_ocp.runtime.export RUN OUT.pt`, or view a run of it (`python run.py mode=eval "
                             f"checkpoint={path} eval.record=5` then `python -m viz --label DIR/rollouts`)")
    return [o for o in overrides if o.startswith(("+experiment=", "experiment=", "domain=", "domain.", "+domain."))]


def policy_recording(path: str | Path, seed: int = 1000000, max_steps: int | None = None) -> Recording:
    """The episode of the policy in ``path`` (a shipped model, a snapshot or a ``checkpoint.pt``) on problem ``seed``."""
    from tamp_ocp.config import build_domain, load_config
    from tamp_ocp.errors import TampOcpError
    from tamp_ocp.runtime import evaluate, load_checkpoint, policy_from_checkpoint
    from viz.labelling import load_rollout

    path = Path(path)
    try:
        state = load_checkpoint(path)
    except TampOcpError as e:
        raise RecordingError(str(e)) from e
    cfg = load_config(policy_overrides(state, path))
    domain = build_domain(cfg)
    try:
        policy = policy_from_checkpoint(state, switch_margin=cfg.eval.switch_margin, domain=domain)
    except TampOcpError as e:
        raise RecordingError(str(e)) from e
    with tempfile.TemporaryDirectory() as tmp:
        evaluate(domain, policy, [domain.sample_problem(int(seed))], max_steps=max_steps or cfg.eval.max_steps, progress=False, record=1,
                 record_dir=tmp)
        rec, _, _ = load_rollout(Path(tmp) / f"rollout_{int(seed)}.npz", domain, domain.make_sim())
    rec.folder = path
    return rec
