"""MiniGrid end to end with the bundled LLM: evaluate --task's JSON, Table 1 from it, and a
few-hundred-step PPO run of the asking policy that loads back as When2Ask."""

from __future__ import annotations

import json

import pytest

from when2ask_manip.cli import main
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.methods import make_policy
from when2ask_manip.mediator.ppo import PPOConfig
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.task_train import TrainTaskConfig, train_task_mediator
from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask, grid_planner


@pytest.fixture(scope="module")
def planner():
    return grid_planner(MiniGridTask("colored-door-key"), threads=1)


def test_evaluate_task_json_and_table1(tmp_path, capsys):
    paths = []
    for method in ("hardcoded", "always"):
        path = tmp_path / f"{method}.json"
        assert main(["evaluate", "--task", "minigrid-simple-door-key", "--method", method,
                     "--episodes", "4", "--torch-threads", "1", "--json", str(path)]) == 0
        report = json.loads(path.read_text())
        s = report["summary"]
        assert report["task"] == "minigrid-simple-door-key" and len(report["episodes"]) == 4
        assert 0.0 <= s["success"]["mean"] <= 1.0 and len(s["success"]["ci95"]) == 2
        assert s["interactions"]["mean"] >= 1 and s["steps"]["mean"] > 0
        assert report["planner"]["model"].startswith("SmolLM2")
        paths.append(str(path))
    always = json.loads((tmp_path / "always.json").read_text())
    assert all(e["interactions"] == e["steps"] for e in always["episodes"])
    capsys.readouterr()
    assert main(["table", *paths]) == 0
    out = capsys.readouterr().out
    assert "| simple-door-key | hardcoded | 1 x 4 |" in out and "100% / 25.78 / 25.8" in out
    solved = sum(a["success"] or b["success"] for a, b in zip(
        json.loads((tmp_path / "hardcoded.json").read_text())["episodes"], always["episodes"],
        strict=True))
    assert f"| simple-door-key | best-of | 1 x 4 | {solved / 4:.1%}" in out


def test_evaluate_task_refuses_never_by_name(capsys):
    assert main(["evaluate", "--task", "minigrid-key-in-box", "--method", "never",
                 "--episodes", "1"]) == 2
    assert "hardcoded, always, random, onchange, when2ask" in capsys.readouterr().err


def test_evaluate_task_refuses_a_remote_planner_by_name(capsys):
    assert main(["evaluate", "--task", "minigrid-key-in-box", "--method", "always",
                 "--episodes", "1", "--backend", "http"]) == 2
    assert "--backend 'http'" in capsys.readouterr().err


def test_ppo_trains_a_few_hundred_steps_and_the_policy_loads(tmp_path, planner):
    task = MiniGridTask("colored-door-key")
    config = TrainTaskConfig(task=task.name, total_steps=512,
                             engine=EngineConfig(num_envs=2, workers=0, torch_threads=1),
                             ppo=PPOConfig(n_steps=128, batch_size=128), checkpoint_every=256,
                             out_dir=str(tmp_path / "run"), val_every=256, val_episodes=2)
    meta = train_task_mediator(config, task, planner)
    assert meta["steps"] >= 512
    # the held-out argmax policy on training seeds training does not draw: before the first
    # update, every 256 steps and at the end
    validation = json.loads((tmp_path / "run" / "validation.json").read_text())
    assert [v["step"] for v in validation] == [0, 256, 512]
    assert all(v["episodes"] == 2 and {"success", "interactions"} <= set(v) for v in validation)
    assert meta["validation"] == validation
    curves = json.loads((tmp_path / "run" / "curves.json").read_text())
    assert curves and {"success", "interactions"} <= set(curves[-1])
    policy = make_policy("when2ask", 0, tmp_path / "run" / "asking_policy.pt")
    env = TaskMediatorEnv(task, planner, TaskMediatorConfig(option_status=True))
    report = evaluate(env, policy, episodes=2, progress=False)
    assert report["checkpoint"].endswith("asking_policy.pt")
    assert all(e["interactions"] >= 1 for e in report["episodes"])
    resumed = train_task_mediator(
        TrainTaskConfig(**{**config.__dict__, "total_steps": 768, "resume": True}), task,
        planner)
    assert resumed["steps"] >= 768


def test_evaluate_task_when2ask_loads_the_shipped_policy(tmp_path):
    path = tmp_path / "w.json"
    assert main(["evaluate", "--task", "minigrid-colored-door-key", "--method", "when2ask",
                 "--episodes", "3", "--torch-threads", "1", "--json", str(path)]) == 0
    report = json.loads(path.read_text())
    assert report["checkpoint"].endswith("minigrid/colored-door-key.pt")
    # a trained asking policy asks a few times, not at every step
    assert all(1 <= e["interactions"] < e["steps"] for e in report["episodes"])
