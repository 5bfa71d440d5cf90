"""The configuration: conf/ against its schema (tamp_ocp/schema.py), experiments that reproduce the commands they
replace, defaults written once, and bad input refused with a named error listing what is valid."""

import dataclasses
import inspect
import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tamp_ocp import schema
from tamp_ocp.config import BASES, CONF_DIR, build_expert, load_config
from tamp_ocp.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
GROUPS = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name not in ("experiment", "sweep"))  # named runs, sweeps: no schema of their own
EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))


def options(group):
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


@pytest.mark.parametrize("group,option", [(g, o) for g in GROUPS for o in options(g)])
def test_every_group_option_composes_into_its_schema(group, option):
    extra = {("policy", "flat"): ["feedback=none"], ("part2", "online"): ["feedback=full"], ("part2", "online_classifier"): ["feedback=full"]}
    cfg = load_config([f"{group}={option}"] + extra.get((group, option), []))
    node = getattr(cfg, group)
    assert type(node) in BASES[group].values(), (group, option, type(node))


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes(name):
    cfg = load_config([f"+experiment={name}"])
    assert isinstance(cfg, schema.Config) and cfg.mode == "train"


def test_the_named_experiments_exist():
    assert {"pick2d_1obj", "pick2d_2obj", "pick2d_5obj", "robosuite_1obj", "robosuite_4obj"} <= set(EXPERIMENTS)


# The command of the 97.5 % and 98.0 % hours (docs/results.md), with the keys of the configuration it ran under, and
# train.recovery_pushes, whose default was 1 then.
OLD_2OBJ = ("runtime=ray runtime.num_cpus=3 domain.n_objects=2 feedback=full policy.task_lr=1e-3 train.planner_labels=true "
            "train.ema_decay=0.999 train.shove_tolerance=0.2 train.q_task_ties=newest budget.minutes=60 train.snapshot_every_s=900 "
            "domain.ocp.d_safe=0.25 runtime.trainer_niceness=5 train.planner_label_ties=planner domain.plan_order=unblocked_legs "
            "policy.task_members=2 policy.motion_members=2 train.recovery_pushes=1")
# old key → new key: the options not in the report moved under train.extensions; domain.ocp holds overrides only
RENAMES = {**{f"train.{k}": f"train.extensions.{k}" for k in (f.name for f in dataclasses.fields(schema.TrainExtensions))},
           "domain.ocp.d_safe": "+domain.ocp.d_safe"}


def renamed(command: str) -> list[str]:
    out = []
    for override in command.split():
        key, _, value = override.partition("=")
        out.append(f"{RENAMES.get(key, key)}={value}")
    return out


def test_pick2d_2obj_is_the_old_command():
    assert load_config(["+experiment=pick2d_2obj"]) == load_config(renamed(OLD_2OBJ))


def test_an_experiment_takes_overrides_on_top():
    cfg = load_config(["+experiment=pick2d_2obj", "budget.minutes=5", "domain.n_objects=1"])
    assert cfg.budget.minutes == 5 and cfg.domain.n_objects == 1 and cfg.policy.task_members == 2


def test_the_default_config_is_the_schema_defaults():
    cfg = load_config()
    assert cfg.domain == schema.Pick2DConfig() and cfg.runtime == schema.InlineConfig()
    for section in ("planner", "feedback", "policy", "tamp", "budget", "train", "rollouts", "eval"):
        assert getattr(cfg, section) == getattr(schema.Config(), section), section
    assert cfg.ocp == schema.OcpConfig(options={"max_time_s": 5.0})


def leaves(node, prefix=""):
    for key, value in node.items():
        if isinstance(value, dict) and value and key not in ("options", "ocp", "task_mix"):
            yield from leaves(value, f"{prefix}{key}.")
        elif key != "defaults":
            yield f"{prefix}{key}", value


def schema_default(cls, dotted):
    obj = cls()
    for part in dotted.split("."):
        obj = getattr(obj, part) if dataclasses.is_dataclass(obj) else obj[part]
    return obj


@pytest.mark.parametrize("group", GROUPS)
def test_group_files_set_only_values_that_differ_from_the_schema(group):
    for option in options(group):
        raw = OmegaConf.to_container(OmegaConf.load(CONF_DIR / group / f"{option}.yaml"))
        base = [d for d in raw.get("defaults", []) if isinstance(d, str) and d.startswith("base_")]
        assert len(base) == 1, f"conf/{group}/{option}.yaml starts from no base_* schema"
        cls = BASES[group][base[0]]
        for key, value in leaves(raw):
            assert value != schema_default(cls, key), f"conf/{group}/{option}.yaml writes {key}={value!r}, the schema default again"


def test_no_comment_in_conf_quotes_a_success_rate():
    quoted = [f"{p.relative_to(ROOT)}: {line.strip()}" for p in CONF_DIR.rglob("*.yaml") for line in p.read_text().splitlines()
              if re.search(r"\d\s*%", line)]
    assert not quoted, quoted


def test_the_package_reads_no_config_with_fallback_defaults():
    found = [f"{p.relative_to(ROOT)}:{i}" for p in (ROOT / "tamp_ocp").rglob("*.py") for i, line in enumerate(p.read_text().splitlines(), 1)
             if re.search(r"\b(cfg|config|conf)\w*(\[[^]]*\]|\.\w+)*\.get\(", line)]
    assert not found, found


def constructors():
    from tamp_ocp import workers
    from tamp_ocp.runtime import InlineRuntime, ray_runtime

    yield InlineRuntime
    yield from (getattr(ray_runtime, n) for n in ("RayRuntime", "_PlannerActor", "_RolloutActor", "_TrainerActor", "_QueueActor", "_DatasetActor"))
    yield from (getattr(workers, n) for n in ("PolicyTrainer", "MotionPlanner", "TaskPlanner", "ProblemSampler", "StructuredRollout",
                                              "StructuredPolicy", "PlannerLabeller"))


def test_no_runtime_or_worker_constructor_takes_more_than_eight_parameters():
    wide = {cls.__name__: len(inspect.signature(cls.__init__).parameters) - 1 for cls in constructors()}
    assert wide and all(n <= 8 for n in wide.values()), wide


@pytest.mark.parametrize("overrides,key,shown", [
    (["train.batch_size=-3"], "train.batch_size", "an integer ≥ 1"),
    (["train.batch_sizee=3"], "train.batch_sizee", "batch_size"),  # unknown key: the section's keys
    (["train.batch_size=abc"], "train.batch_size", "could not be converted"),  # wrong type
    (["+experiment=pick2d_9obj"], "experiment", "pick2d_2obj"),  # unknown experiment: the experiments
    (["domain=pick3d"], "domain", "robosuite"),  # unknown group option: the options
    (["mode=fly"], "mode", "plan, train"),
    (["policy=flat", "feedback=full"], "feedback", "none while policy=flat"),
    (["train.extensions.free_rollouts=0.5"], "train.extensions.free_rollouts", "0 without train.extensions.planner_labels"),
    (["train.extensions.q_task_ties=random"], "train.extensions.q_task_ties", "newest, oldest"),
    (["train.extensions.execution_noise=-0.1"], "train.extensions.execution_noise", "[0, 1]"),
    (["runtime=ray", "runtime.trainer_niceness=30"], "runtime.trainer_niceness", "[0, 19]"),
    (["runtime=ray", "runtime.max_restarts=-1"], "runtime.max_restarts", "[0, inf]"),
    (["+experiment=pick2d_2obj", "runtime=inline"], "runtime.num_cpus", "torch_threads"),  # a key the experiment sets: Ray's
    (["policy.task_lr=-1e-3"], "policy.task_lr", "policy.task_lr=-0.001 is not valid; valid: a number > 0"),
    (["policy.task_members=0"], "policy.task_members", "valid: an integer ≥ 1"),
    (["train.extensions.ema_decay=1.0"], "train.extensions.ema_decay", "valid: a number in [0, 1)"),
    (["train.extensions.planner_label_ties=equal"], "train.extensions.planner_label_ties", "valid: followed, planner"),
    (["eval.switch_margin=-1"], "eval.switch_margin", "valid: a number in [0, inf)"),
    # checked where the config is built into a domain, a planner and a solver (run.py's second step)
    (["domain.n_objects=7"], "domain.n_objects", "1, 2, 3, 4, 5"),
    (["+planner.options.search=bfs"], "planner.options.search", "lama-first"),
    (["+ocp.options.trust=2"], "ocp.options.trust", "trust_radius"),  # an unknown solver option: its fields
    (["+domain.ocp.dsafe=0.2"], "domain.ocp.dsafe", "d_safe"),  # an unknown OCP parameter: its fields
])
def test_bad_input_is_a_named_error_with_the_valid_choices(overrides, key, shown):
    """What run.py composes and builds (python run.py OVERRIDES exits 2 with this message: tests/test_run.py)."""
    with pytest.raises(ConfigError) as e:
        build_expert(load_config(overrides))
    assert e.value.key == key and shown in str(e.value), str(e.value)


def test_base_schemas_are_not_offered_as_options():
    with pytest.raises(ConfigError) as e:
        load_config(["runtime=threads"])
    assert "inline" in e.value.choices and not any(c.startswith("base_") for c in e.value.choices)


SWEEPS = sorted(p.stem for p in (ROOT / "conf" / "sweep").glob("*.yaml"))


@pytest.mark.parametrize("name", SWEEPS)
def test_every_sweep_names_its_jobs_and_each_job_composes(name, tmp_path):
    """``python run.py -m +sweep=NAME``: the sweeper's params, as Hydra expands them (a cartesian product of the
    comma-separated values), each compose into a valid config that evaluates its snapshots after training."""
    import itertools

    from hydra import compose, initialize_config_dir

    from tamp_ocp.config import CONF_DIR, register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        params = compose("config", overrides=[f"+sweep={name}"], return_hydra_config=True).hydra.sweeper.params
    choices = [[f"{k}={v.strip()}" for v in str(values).split(",")] for k, values in params.items()]
    jobs = list(itertools.product(*choices))
    assert len(jobs) >= 2
    labels = tmp_path / "labels.jsonl"  # the offline variant's file (sweeps/fig18_part2.sh writes it)
    labels.write_text("")
    for job in jobs:
        cfg = load_config([*job, f"part2.labels={labels}"])
        assert cfg.mode == "train" and cfg.eval.after_training and cfg.train.snapshot_every_s
