"""The built wheel carries its assets and puts only when2ask_manip at the top of site-packages:
install it in a scratch venv and run the env from it."""

from __future__ import annotations

import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_installs_and_finds_its_assets(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q",
                    "-w", str(wheels)], check=True)
    wheel = next(wheels.glob("when2ask_manip-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    top = {name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")}
    assert top == {"when2ask_manip"}, top
    assert {"when2ask_manip/skills/experts.py", "when2ask_manip/mediator/tasks/pickplace/env.py",
            "when2ask_manip/planner/planner.py", "when2ask_manip/cli/main.py"} <= names
    env_dir = tmp_path / "venv"
    # System site-packages supply the heavy dependencies; the package itself comes from the wheel.
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    python = env_dir / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
                   check=True)
    code = (
        "import when2ask_manip, when2ask_manip.paths as p, when2ask_manip.skills.experts;"
        "from when2ask_manip.env import PickPlaceEnv;"
        "e = PickPlaceEnv(split='test', depth_size=32); o, _ = e.reset(seed=0); e.close();"
        "print(when2ask_manip.__file__); print(p.assets_dir()); print(o['depth'].shape);"
        "import when2ask_manip.planner, when2ask_manip.cli, when2ask_manip.mediator.methods;"
        "import importlib.util as u; print(u.find_spec('skills'), u.find_spec('mediator'))"
    )
    out = subprocess.run([str(python), "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert str(env_dir) in out[-4] and str(env_dir) in out[-3]  # not the source checkout
    assert out[-2] == "(32, 32, 1)"
    assert out[-1] == "None None"  # no generic top-level packages
    cli = subprocess.run([str(env_dir / "bin" / "when2ask-manip"), "train-skill", "--help"],
                         cwd=tmp_path, capture_output=True, text=True, check=True)
    assert "--nav-handoff-prob" in cli.stdout and cli.stderr == "", cli.stderr
