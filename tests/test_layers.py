"""The import direction of DESIGN.md §2, checked by parsing every module's imports (schema, the configuration dataclasses,
stands just above errors, so every layer can take them; bench drives the loop as run.py
does, through config: it stands above it)."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tamp_ocp"
LEVEL = {"errors": 0, "io": 0, "schema": 0.5, "task": 1, "robot": 1, "ocp": 2, "domains": 3, "tamp": 4, "envs": 5, "policy": 5,
         "data": 5, "workers": 6, "runtime": 7, "config": 8, "bench": 9, "report": 9, "__init__": 0}
FORBIDDEN = {"ocp": {"torch", "mujoco", "dm_control", "robosuite", "tensordict", "torchrl"},
             "policy": {"casadi", "pinocchio", "coal", "mujoco", "dm_control", "robosuite"},
             "task": {"pinocchio", "coal", "casadi", "torch", "mujoco"},
             "robot": {"torch", "mujoco", "dm_control"}}


def imports_of(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def test_every_package_part_has_a_level():
    parts = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir() if not p.name.startswith("__pycache__")}
    assert parts <= set(LEVEL), parts - set(LEVEL)


def test_imports_point_one_way():
    bad = []
    for path in PACKAGE.rglob("*.py"):
        part = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        for name in imports_of(path):
            top = name.split(".")[0]
            if top in FORBIDDEN.get(part, ()):
                bad.append(f"{path.relative_to(PACKAGE)} imports {name}")
            if top == "tamp_ocp" and name.count(".") >= 1:
                target = name.split(".")[1]
                if target != part and LEVEL[target] >= LEVEL[part]:
                    bad.append(f"{path.relative_to(PACKAGE)} ({part}) imports {name} ({target})")
    assert not bad, "\n".join(bad)


def test_the_check_catches_a_wrong_import(tmp_path):
    fake = tmp_path / "mod.py"
    fake.write_text("from tamp_ocp.domains import make_domain\nimport torch\nfrom viz.app import Viewer\n")
    assert set(imports_of(fake)) == {"tamp_ocp.domains", "torch", "viz.app"}


def test_nothing_in_the_package_imports_the_viewer():
    bad = [f"{path.relative_to(PACKAGE)} imports {name}" for path in PACKAGE.rglob("*.py") for name in imports_of(path)
           if name.split(".")[0] == "viz"]
    assert not bad, "\n".join(bad)

