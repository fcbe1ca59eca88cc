"""The import layers point one way: core <- skills <- mediator <- the CLI and the scripts."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Folder -> the package it installs as, lowest layer first; the command line (cli/) is the top
# layer, the one place beside the scripts that wires all the others.
LAYERS = [("when2ask_manip", "when2ask_manip"), ("skills", "when2ask_manip.skills"),
          ("mediator", "when2ask_manip.mediator"), ("cli", "when2ask_manip.cli")]


def imported_modules(path: Path) -> list[str]:
    """Absolute module names a file imports, inside functions too."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return names


def layer_of(module: str) -> int | None:
    """Index in LAYERS of the package a module belongs to (None: not ours)."""
    found = None
    for i, (_, package) in enumerate(LAYERS):
        if module == package or module.startswith(package + "."):
            found = i  # the deepest match: when2ask_manip.skills is layer 1, not 0
    return found


@pytest.mark.parametrize("folder, layer", [(f, i) for i, (f, _) in enumerate(LAYERS)])
def test_no_module_imports_a_layer_above_its_own(folder, layer):
    upward = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for name in imported_modules(path):
            if name.split(".")[0] in ("skills", "mediator", "cli"):
                upward.append(f"{path.relative_to(ROOT)} imports {name} (not installed: use "
                              f"when2ask_manip.{name})")
            above = layer_of(name)
            if above is not None and above > layer:
                upward.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not upward, "\n".join(upward)


def test_the_layer_test_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from when2ask_manip.mediator.tasks.pickplace.env import "
                   "MediatorEnv\n")
    assert [layer_of(n) for n in imported_modules(bad)] == [2, 2]
    assert layer_of("when2ask_manip.options") == 0 and layer_of("numpy") is None
    assert layer_of("when2ask_manip.cli.args") == 3


def test_the_core_folder_holds_only_the_core():
    """Each layer is a top-level folder: none sits inside the core package's folder."""
    inside = [f.name for f in (ROOT / "when2ask_manip").iterdir()
              if f.name in {folder for folder, _ in LAYERS}]
    assert not inside, f"when2ask_manip/ holds the layer folders {inside}"


# The mediator's own modules (mediator/*.py) are task-generic: they take the task as an argument
# and import nothing of Pick&Place (the env, the skills, its translator and options, its folder
# mediator/tasks/pickplace/) or MiniGrid; each task's code is its folder under mediator/tasks/.
TASK_GENERIC = sorted(p.name for p in (ROOT / "mediator").glob("*.py"))
TASK_SPECIFIC = ("when2ask_manip.env", "when2ask_manip.task", "when2ask_manip.options",
                 "when2ask_manip.specs", "when2ask_manip.minigrid", "when2ask_manip.skills",
                 "when2ask_manip.mediator.tasks", "minigrid", "robosuite", "mujoco")


@pytest.mark.parametrize("name", TASK_GENERIC)
def test_task_generic_mediator_modules_import_no_task(name):
    found = [m for m in imported_modules(ROOT / "mediator" / name)
             if m.startswith(TASK_SPECIFIC)]
    assert not found, f"mediator/{name} imports {found}"
