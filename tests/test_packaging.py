"""The built wheel carries its assets: install it in a scratch venv and run the env from it."""

from __future__ import annotations

import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_installs_and_finds_its_assets(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q",
                    "-w", str(wheels)], check=True)
    wheel = next(wheels.glob("when2ask_manip-*.whl"))
    env_dir = tmp_path / "venv"
    # System site-packages supply the heavy dependencies; the package itself comes from the wheel.
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    python = env_dir / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
                   check=True)
    code = (
        "import when2ask_manip, when2ask_manip.paths as p, skills.experts;"
        "from when2ask_manip.env import PickPlaceEnv;"
        "e = PickPlaceEnv(split='test', depth_size=32); o, _ = e.reset(seed=0); e.close();"
        "print(when2ask_manip.__file__); print(p.assets_dir()); print(o['depth'].shape)"
    )
    out = subprocess.run([str(python), "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert str(env_dir) in out[-3] and str(env_dir) in out[-2]  # not the source checkout
    assert out[-1] == "(32, 32, 1)"
