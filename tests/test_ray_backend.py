"""The engine's Ray backend and the Ray sweep on a real two-node Ray cluster on 127.0.0.1 (a
head and one worker node, one CPU each): the same records and the same result files as the
local backend, errors named by slot, a sweep that resumes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from when2ask_manip.worker_pool import SlotFactory, WorkerError, make_pool

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.slow  # a cluster's start costs tens of seconds on 2 cores

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cluster():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    ray.init(address=c.address, include_dashboard=False, log_to_driver=False)
    yield c
    ray.shutdown()
    c.shutdown()


def test_the_pool_answers_as_the_local_one_from_both_nodes(cluster):
    pool = make_pool(SlotFactory(list), 4, 2, backend="ray", ray_address=cluster.address)
    local = make_pool(SlotFactory(list), 4, 2, backend="local")
    try:
        for p in (pool, local):
            p.call("append", {s: (10 * s,) for s in range(4)})
            p.call("append", {1: ("b",), 2: ("c",)})
        assert pool.call_all("copy") == local.call_all("copy") == [[0], [10, "b"], [20, "c"],
                                                                     [30]]
        assert [pool.owner(s) for s in range(4)] == [local.owner(s) for s in range(4)]
        nodes = ray.get([a.ready.remote() for a in pool._actors])  # (status, pid) per actor
        assert all(status == "ready" for status, _ in nodes)
        assert len(ray.nodes()) == 2
        first = pool.submit("pop", {0: ()})  # two calls in flight, collected in order
        second = pool.submit("copy", {3: ()})
        assert pool.collect(first) == {0: 0} and pool.collect(second) == {3: [30]}
        with pytest.raises(WorkerError, match="slot 0: pop raised IndexError") as err:
            pool.call("pop", {0: ()})
        assert err.value.slot == 0 and pool.closed
    finally:
        pool.close()
        local.close()


def test_bad_backend_is_named():
    with pytest.raises(ValueError, match="backend='spark' is not allowed"):
        make_pool(SlotFactory(list), 2, 1, backend="spark")
    from when2ask_manip.engine import EngineConfig

    with pytest.raises(ValueError, match="worker_backend 'ray'"):
        EngineConfig(workers=0, worker_backend="ray")


def _records(worker_backend: str, address: str) -> list[dict]:
    from when2ask_manip.engine import EngineConfig
    from when2ask_manip.mediator.baselines import RandomMediator
    from when2ask_manip.mediator.evaluate import evaluate
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
    from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
    from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv

    venv = VecMediatorEnv(rule_planner, MediatorConfig(split="test", depth_size=32,
                                                       max_episode_steps=120),
                          engine=EngineConfig(num_envs=2, workers=2,
                                              worker_backend=worker_backend,
                                              ray_address=address))
    try:
        records = evaluate(venv, RandomMediator(0.3), 3, seed=4)["episodes"]
    finally:
        venv.close()
    return [{k: v for k, v in r.items() if not k.endswith("wall_s")} for r in records]


def test_the_engine_on_ray_gives_the_local_records(cluster):
    assert _records("ray", cluster.address) == _records("local", "")


def test_skill_collection_on_ray_gives_the_local_rollouts(cluster):
    """train-skill's collection (--engine.workers W --engine.worker-backend ray): the same rollouts
    as on local worker processes, Navigate's early stops ending episodes in the actors."""
    import numpy as np
    import torch

    from when2ask_manip.skills.checkpoint import build_policy
    from when2ask_manip.skills.pool_vec_env import PoolSkillVecEnv
    from when2ask_manip.skills.rollout import Collector
    from when2ask_manip.skills.skill_env import SkillEnvConfig

    def collect(backend: str):
        vec = PoolSkillVecEnv(SkillEnvConfig(skill="navigate", depth_size=64), 2,
                              input_size=32, workers=2, seed=5, backend=backend,
                              ray_address=cluster.address)
        torch.manual_seed(0)
        collector = Collector(vec, build_policy("navigate", base_planes=8, hidden_size=32))
        collector.restart(2)
        try:
            return [collector.collect(16, rng=np.random.default_rng(k)) for k in range(2)]
        finally:
            vec.close()

    local, on_ray = collect("local"), collect("ray")
    for a, b in zip(local, on_ray, strict=True):
        for k in ("depth", "sensors"):
            np.testing.assert_array_equal(a.obs[k], b.obs[k])
        for k in ("actions", "rewards", "dones"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))


def _without_walls(value):
    if isinstance(value, dict):
        return {k: _without_walls(v) for k, v in value.items() if "wall" not in k}
    if isinstance(value, list):
        return [_without_walls(v) for v in value]
    return value


def _sweep(out: Path, *extra: str) -> dict:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "sweep.py"), "--out-dir", str(out),
         "--methods", "hardcoded", "--regimes", "gated", "--episodes", "2", "--chunk", "1",
         "--evaluate-args", "--actor scripted --num-envs 1 --workers 1", "--json", *extra],
        capture_output=True, text=True, env=env, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_sweep_on_the_cluster_writes_the_local_sweeps_files_and_resumes(cluster, tmp_path):
    on_ray = _sweep(tmp_path / "ray", "--ray-address", cluster.address)
    here = _sweep(tmp_path / "here")
    assert on_ray["cells"] == here["cells"] == 2
    for name in ("cells/gated_hardcoded_s0_e0-0.json", "cells/gated_hardcoded_s0_e1-1.json",
                 "runs/gated_hardcoded_s0.json"):
        a = json.loads((tmp_path / "ray" / name).read_text())
        b = json.loads((tmp_path / "here" / name).read_text())
        assert _without_walls(a) == _without_walls(b), name
    merged = json.loads((tmp_path / "ray" / "runs/gated_hardcoded_s0.json").read_text())
    assert [e["seed"] for e in merged["episodes"]] == [0, 1]
    table = (tmp_path / "ray" / "table_gated.md").read_text()
    assert "| hardcoded | 2 |" in table
    # Resuming: a finished cell is not rerun; a lost one is.
    lost = tmp_path / "ray" / "cells/gated_hardcoded_s0_e1-1.json"
    kept = tmp_path / "ray" / "cells/gated_hardcoded_s0_e0-0.json"
    kept_mtime = kept.stat().st_mtime_ns
    lost.unlink()
    _sweep(tmp_path / "ray", "--ray-address", cluster.address)
    assert lost.exists() and kept.stat().st_mtime_ns == kept_mtime


def test_a_training_sweep_on_the_cluster_trains_and_evaluates_as_here(cluster, tmp_path):
    """A MiniGrid When2Ask trained and evaluated as sweep cells: the same training curve and
    the same episodes on the cluster as here."""
    extra = ("--rooms", "simple-door-key", "--methods", "", "--penalties", "0.05",
             "--episodes", "2", "--train-args", "--total-steps 64 --num-envs 2 --ppo.n-steps 32 "
             "--ppo.batch-size 32 --checkpoint-every 64")

    def sweep(out: Path, *more: str) -> dict:
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), "--out-dir",
                               str(out), *extra, "--json", *more], capture_output=True,
                              text=True, env=dict(os.environ), timeout=1200)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        return json.loads(proc.stdout.strip().splitlines()[-1])

    on_ray = sweep(tmp_path / "ray", "--ray-address", cluster.address)
    here = sweep(tmp_path / "here")
    assert on_ray["trainings"] == here["trainings"] == 1
    train = "train/minigrid-simple-door-key_pen0.05_t0"
    curves = [json.loads((tmp_path / d / train / "curves.json").read_text())
              for d in ("ray", "here")]
    assert _without_walls(curves[0]) == _without_walls(curves[1])
    run = "runs/minigrid-simple-door-key_when2ask-pen0.05-t0_s0.json"
    a, b = (json.loads((tmp_path / d / run).read_text())["episodes"] for d in ("ray", "here"))
    assert _without_walls(a) == _without_walls(b) and len(a) == 2
