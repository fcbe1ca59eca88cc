"""Every script's flags: generated from its settings dataclass, its --help printing, its bad
values refused as they parse."""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from when2ask_manip.config_args import add_config_args, config_from_args

ROOT = Path(__file__).resolve().parents[2]
# The runnable scripts (rule_probes.py is a module of user policies, run through evaluate).
SCRIPTS = sorted(p.name for p in (ROOT / "scripts").glob("*.py")
                 if '__name__ == "__main__"' in p.read_text())


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_every_script_prints_its_help(script):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / script), "--help"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage:" in proc.stdout and "--" in proc.stdout


def test_no_script_writes_its_settings_flags_by_hand():
    """Only positional arguments and the odd action switch are left outside a dataclass."""
    hand = {}
    for script in SCRIPTS:
        text = (ROOT / "scripts" / script).read_text()
        flags = [line.split('"')[1] for line in text.splitlines()
                 if ".add_argument(" in line and '"--' in line]
        if flags:
            hand[script] = flags
    assert hand == {"minigrid_table.py": ["--ship"]}


def _parse(cls, argv, **kwargs):
    p = argparse.ArgumentParser()
    add_config_args(p, cls, **kwargs)
    return config_from_args(cls, p.parse_args(argv))


def test_bench_env_keeps_its_switches_and_nests_the_benchmarks_config():
    bench_env = _script("bench_env")
    aliases = {"--all-cores": ("bench.one_core", False)}
    args = _parse(bench_env.BenchEnvArgs, ["--all-cores", "--no-robosuite", "--steps", "5",
                                           "--sizes", "64"], aliases=aliases)
    assert args.bench == bench_env.BenchConfig(steps=5, sizes=(64,), one_core=False,
                                               robosuite=False)
    assert _parse(bench_env.BenchEnvArgs, [], aliases=aliases).bench == bench_env.BenchConfig()


def test_a_scripts_bad_value_is_refused_by_name():
    for argv, message in (
            (["bench_planner.py", "--rounds", "0"], "--rounds: 0 is not a positive int"),
            (["free_facts_eval.py", "--reading", "cooked"], "invalid choice: 'cooked'"),
            (["merge_reports.py", "a.json"], "the following arguments are required: --out")):
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / argv[0]), *argv[1:]],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
