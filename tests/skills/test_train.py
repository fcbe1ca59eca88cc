"""A short DAgger + PPO run writes a checkpoint and resumes from it; bad configs are named."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from when2ask_manip.config_args import config_from_dict
from when2ask_manip.skills.checkpoint import (
    build_policy,
    load_skill_policy,
    save_skill,
    skill_payload,
)
from when2ask_manip.skills.skill_env import SkillEnvConfig
from when2ask_manip.skills.train import TrainSkillConfig, load_dagger_data, train_skill


def _config(tmp_path, **kw) -> TrainSkillConfig:
    base = dict(skill="place", out_dir=str(tmp_path / "run"), num_envs=2, workers=0,
                depth_size=64, base_planes=8, hidden_size=32, warm_start_steps=128,
                dagger_rounds=2, bc_updates=2, rollout_steps=32, ppo_steps=128, torch_threads=2)
    # Flat keyword arguments, as a run config written before the env was nested: the skill
    # env's fields move into TrainSkillConfig.env.
    return config_from_dict(TrainSkillConfig, {**base, **kw})


def test_train_writes_and_resumes(tmp_path):
    first = train_skill(_config(tmp_path))
    assert first["phase"] == "done" and first["steps"] == 256
    run = tmp_path / "run"
    assert (run / "warm_start.pt").exists() and (run / "last.pt").exists()
    metrics = json.loads((run / "metrics.json").read_text())
    assert [h["phase"] for h in metrics["history"]] == ["dagger", "dagger", "ppo", "ppo"]
    before = torch.load(run / "last.pt", weights_only=True)["state_dict"]
    with pytest.raises(FileExistsError, match="--resume"):
        train_skill(_config(tmp_path))
    second = train_skill(_config(tmp_path, ppo_steps=256, ppo_lr=3e-5, ppo_log_std=-4.0,
                                 resume=True))
    assert second["steps"] == 384  # continued: only the missing 128 PPO steps were run
    saved = torch.load(run / "last.pt", weights_only=True)
    assert [g["lr"] for g in saved["optimizer"]["param_groups"]] == [3e-5]  # the new --ppo-lr
    # --ppo-log-std sets sigma where PPO starts only, not in a run resumed after PPO steps.
    assert (saved["state_dict"]["log_std"] - before["log_std"]).abs().max() < 0.1
    metrics = json.loads((run / "metrics.json").read_text())
    assert len(metrics["history"]) == 6
    after = torch.load(run / "last.pt", weights_only=True)["state_dict"]
    assert any(not torch.equal(before[k], after[k]) for k in before)
    policy, payload = load_skill_policy(run / "last.pt")
    assert payload["skill"] == "place" and payload["model_kwargs"]["hidden_size"] == 32


def test_ppo_log_std_sets_sigma_where_ppo_starts(tmp_path):
    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0))
    run = tmp_path / "run"
    warm = torch.load(run / "last.pt", weights_only=True)["state_dict"]["log_std"]
    assert (warm == -1.6).all()  # behaviour cloning never moves sigma
    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=64,
                        ppo_log_std=-3.0, resume=True))
    after = torch.load(run / "last.pt", weights_only=True)["state_dict"]["log_std"]
    assert (after - -3.0).abs().max() < 0.05  # one PPO rollout's updates move it by ~1e-3


def test_resume_with_more_dagger_rounds_extends_the_warm_start(tmp_path):
    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0))
    run = tmp_path / "run"
    # Same rounds of 64 steps each: two more rounds, the last one policy-only.
    more = train_skill(_config(tmp_path, dagger_rounds=3, warm_start_steps=192, ppo_steps=0,
                               resume=True))
    assert more["phase"] == "done" and more["steps"] == 192
    history = json.loads((run / "metrics.json").read_text())["history"]
    assert [(h["round"], h["expert_prob"]) for h in history] == [(0, 0.0), (1, 0.5), (2, 0.0)]
    data = load_dagger_data(run, 3)
    assert data["starts"].shape[1] == 3 * 2  # every round's sequences kept (2 envs)
    # Every round's policy stays selectable; the last one is the warm start's (fp16 copy).
    assert sorted(p.name for p in (run / "rounds").iterdir()) == [
        "round_00.pt", "round_01.pt", "round_02.pt"]
    last, meta = load_skill_policy(run / "rounds" / "round_02.pt")
    warm, _ = load_skill_policy(run / "warm_start.pt")
    assert meta["round"] == 2 and meta["weights"] == "fp16"
    for k, v in warm.state_dict().items():
        assert torch.allclose(last.state_dict()[k], v, rtol=1e-2, atol=1e-3), k
    first, _ = load_skill_policy(run / "rounds" / "round_00.pt")
    assert any(not torch.allclose(first.state_dict()[k], v) for k, v in warm.state_dict().items())


def test_bad_config_is_named(tmp_path):
    with pytest.raises(ValueError, match="skill='jump'"):
        config_from_dict(TrainSkillConfig, {"skill": "jump"})
    with pytest.raises(ValueError, match="depth_size=100"):
        config_from_dict(TrainSkillConfig, {"depth_size": 100})
    with pytest.raises(ValueError, match="polish_updates=10 needs DAgger data"):
        TrainSkillConfig(warm_start_steps=0, polish_updates=10)
    with pytest.raises(ValueError, match="pick_teacher='oracle'"):
        config_from_dict(TrainSkillConfig, {"pick_teacher": "oracle"})
    with pytest.raises(ValueError, match="env.split='test' is not allowed"):
        TrainSkillConfig(env=SkillEnvConfig(split="test"))


def test_polish_runs_after_the_rounds_and_resumes(tmp_path):
    run = tmp_path / "run"
    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0,
                        polish_updates=150))
    history = json.loads((run / "metrics.json").read_text())["history"]
    polish = [h for h in history if h["phase"] == "polish"]
    assert [h["updates"] for h in polish] == [100, 150]
    assert polish[0]["lr"] == pytest.approx(5e-4)  # cosine from bc_lr ...
    assert 0 < polish[1]["lr"] < polish[0]["lr"]  # ... toward 0
    assert all(h["steps"] == 64 for h in polish)  # no environment steps
    warm, _ = load_skill_policy(run / "warm_start.pt")
    before, _ = load_skill_policy(run / "rounds" / "round_00.pt")
    assert any(not torch.allclose(before.state_dict()[k], v, rtol=1e-2, atol=1e-3)
               for k, v in warm.state_dict().items())  # warm_start.pt is the polished policy
    # An interrupted polish (phase "polish", 50 of 150 done) runs only the remaining 100.
    payload = torch.load(run / "last.pt", weights_only=True)
    payload.update(phase="polish", polish_done=50)
    torch.save(payload, run / "last.pt")
    out = train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0,
                              polish_updates=150, resume=True))
    assert out["phase"] == "done" and out["steps"] == 64
    history = json.loads((run / "metrics.json").read_text())["history"]
    assert [h["updates"] for h in history if h["phase"] == "polish"] == [100, 150, 150]
    # A finished run resumed with more polish updates polishes on.
    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0,
                        polish_updates=250, resume=True))
    history = json.loads((run / "metrics.json").read_text())["history"]
    assert [h["updates"] for h in history if h["phase"] == "polish"][-1] == 250
    # One more DAgger round: the polish after it starts over (from bc_lr).
    train_skill(_config(tmp_path, dagger_rounds=2, warm_start_steps=128, ppo_steps=0,
                        polish_updates=100, resume=True))
    history = json.loads((run / "metrics.json").read_text())["history"]
    assert [h["phase"] for h in history[-2:]] == ["dagger", "polish"]
    assert history[-1]["updates"] == 100 and history[-1]["lr"] == pytest.approx(5e-4)


def test_init_from_starts_ppo_from_a_checkpoint(tmp_path):
    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0))
    source = tmp_path / "run" / "last.pt"
    src, _ = load_skill_policy(source)
    fresh = _config(tmp_path, out_dir=str(tmp_path / "fine"), warm_start_steps=0,
                    init_from=str(source), ppo_steps=0)
    assert train_skill(fresh)["steps"] == 0
    copied, _ = load_skill_policy(tmp_path / "fine" / "last.pt")
    for k, v in src.state_dict().items():
        assert torch.equal(copied.state_dict()[k], v), k  # no warm start, no step: the source
    out = train_skill(_config(tmp_path, out_dir=str(tmp_path / "fine"), warm_start_steps=0,
                              init_from=str(source), ppo_steps=64, resume=True))
    history = json.loads((tmp_path / "fine" / "metrics.json").read_text())["history"]
    assert out["steps"] == 64 and [h["phase"] for h in history] == ["ppo"]
    # DAgger rounds from the source's weights: the first round's policy-acted episodes are
    # the source's, and the rounds' expert shares start at expert_share.
    dag = train_skill(_config(tmp_path, out_dir=str(tmp_path / "dag"), init_from=str(source),
                              warm_start_steps=128, dagger_rounds=2, expert_share=0.25,
                              ppo_steps=0))
    history = json.loads((tmp_path / "dag" / "metrics.json").read_text())["history"]
    assert dag["steps"] == 128 and [h["expert_prob"] for h in history] == [0.25, 0.0]
    with pytest.raises(ValueError, match="expert_share=1.5 is not allowed"):
        _config(tmp_path, expert_share=1.5)
    with pytest.raises(FileNotFoundError, match="init_from='nowhere.pt'"):
        _config(tmp_path, warm_start_steps=0, init_from="nowhere.pt")
    with pytest.raises(ValueError, match="is a place checkpoint, not pick"):
        train_skill(_config(tmp_path, skill="pick", out_dir=str(tmp_path / "p"),
                            warm_start_steps=0, init_from=str(source)))
    with pytest.raises(ValueError, match=r"set hidden_size=32 \(not 64\)"):
        train_skill(_config(tmp_path, out_dir=str(tmp_path / "h"), hidden_size=64,
                            warm_start_steps=0, init_from=str(source)))
    one_layer = tmp_path / "one_layer.pt"
    save_skill(one_layer, skill_payload(build_policy("place", base_planes=8, hidden_size=32,
                                                     lstm_layers=1), "place", {}, 0, "x"))
    with pytest.raises(ValueError, match="'lstm_layers': 1}, which train_skill.py does not"):
        train_skill(_config(tmp_path, out_dir=str(tmp_path / "l"), warm_start_steps=0,
                            init_from=str(one_layer)))


@pytest.mark.parametrize("fail_at_call", [  # 2: round 1's BC, after its data was written
    2, pytest.param(3, marks=pytest.mark.slow)])  # 3: the polish's start
def test_an_interrupted_run_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch,
                                                                fail_at_call):
    """Killed inside a round (its data on disk, its checkpoint not) or at the polish's start,
    then resumed: the same data, counters and weights as a run that was never stopped."""
    import when2ask_manip.skills.train as train_module

    kw = dict(dagger_rounds=2, warm_start_steps=128, polish_updates=4, ppo_steps=0)
    whole = train_skill(_config(tmp_path, out_dir=str(tmp_path / "whole"), **kw))
    real, calls = train_module.bc_updates, []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == fail_at_call:
            raise KeyboardInterrupt("killed")
        return real(*args, **kwargs)

    monkeypatch.setattr(train_module, "bc_updates", failing)
    with pytest.raises(KeyboardInterrupt):
        train_skill(_config(tmp_path, out_dir=str(tmp_path / "cut"), **kw))
    monkeypatch.setattr(train_module, "bc_updates", real)
    resumed = train_skill(_config(tmp_path, out_dir=str(tmp_path / "cut"), resume=True, **kw))
    assert resumed["steps"] == whole["steps"] == 128
    for k in range(2):
        with np.load(tmp_path / "whole" / "dagger_data" / f"round_{k:02d}.npz") as a, \
                np.load(tmp_path / "cut" / "dagger_data" / f"round_{k:02d}.npz") as b:
            assert a.files == b.files
            for key in a.files:
                assert np.array_equal(a[key], b[key]), (k, key)

    def history(run: str) -> list[dict]:
        entries = json.loads((tmp_path / run / "metrics.json").read_text())["history"]
        return [{k: v for k, v in e.items() if k != "wall_s"} for e in entries]

    assert history("cut") == history("whole")
    a = torch.load(tmp_path / "whole" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "cut" / "last.pt", weights_only=True)
    assert (a["round"], a["polish_done"], a["step"]) == (b["round"], b["polish_done"], b["step"])
    for key, value in a["state_dict"].items():
        assert torch.equal(value, b["state_dict"][key]), key


def test_engine_and_test_curve(tmp_path):
    """DAgger and PPO collected on the engine's pool, the policy evaluated on held-out test
    episodes before training, every eval_every env steps and at the end; a resumed run
    continues the same curve."""
    kw = dict(workers=1, eval_every=128, eval_episodes=2)
    out = train_skill(_config(tmp_path, **kw))
    assert out["phase"] == "done" and out["steps"] == 256
    run = tmp_path / "run"
    curve = json.loads((run / "test_curve.json").read_text())
    assert [(c["steps"], c["after"]) for c in curve] == [(0, "dagger"), (128, "ppo"),
                                                         (256, "ppo")]
    assert all(0.0 <= c["test_success"] <= 1.0 and c["test_episodes"] == 2 for c in curve)
    assert (run / "test_curve.png").stat().st_size > 1000
    assert sorted(p.name for p in (run / "tests").iterdir()) == [
        "dagger_00000000.pt", "ppo_00000128.pt", "ppo_00000256.pt"]
    train_skill(_config(tmp_path, **kw, ppo_steps=256, resume=True))
    curve = json.loads((run / "test_curve.json").read_text())
    assert [c["steps"] for c in curve] == [0, 128, 256, 384]


def test_the_shipped_skill_training_command_parses_back_to_the_run_config():
    """scripts/ship_skill.py writes the run's command line into the shipped JSON: parsed by
    train-skill's own flags it gives the run's config again, switches (True and False) too."""
    import argparse
    import importlib.util
    import shlex
    import sys
    from dataclasses import asdict
    from pathlib import Path

    from when2ask_manip.config_args import add_config_args, config_from_args

    path = Path(__file__).resolve().parents[2] / "scripts" / "ship_skill.py"
    spec = importlib.util.spec_from_file_location("ship_skill", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["ship_skill"] = module  # its settings dataclass looks its module up
    spec.loader.exec_module(module)
    config = TrainSkillConfig(env=SkillEnvConfig(skill="navigate", stop_label_in_hand=True,
                                                 stop_label_fraction=0.8, nav_handoff_prob=0.5,
                                                 nav_handoff_targets="sink", start_back=0.3),
                              privileged_critic=True, critic_warmup_steps=1024,
                              ppo_log_std=-3.0)
    command = module._train_command(asdict(config))
    assert "--env.stop-label-in-hand" in command and "True" not in command, command
    assert "--env.start-back 0.3" in command  # a skill-env field train-skill could not set
    # A shipped skill's JSON records the flat spellings of before; they still parse.
    old = module._train_command({**asdict(config)["env"], "privileged_critic": True})
    assert "--env.skill navigate" in old
    parser = argparse.ArgumentParser()
    add_config_args(parser, TrainSkillConfig)
    parsed = config_from_args(TrainSkillConfig, parser.parse_args(shlex.split(command)[2:]))
    assert parsed == config


def test_init_from_widens_an_arm_only_place_to_habitats_mobile_one(tmp_path):
    """A Place trained with the arm alone starts habitat's mobile Place (11 outputs): its arm
    and grip weights at their env dims, the base dims fresh, so the widened network's arm
    and grip act as the source's on the first step."""
    from when2ask_manip.skills.skill_env import skill_action_index

    train_skill(_config(tmp_path, dagger_rounds=1, warm_start_steps=64, ppo_steps=0))
    source = tmp_path / "run" / "last.pt"
    src, _ = load_skill_policy(source)
    cfg = _config(tmp_path, out_dir=str(tmp_path / "mobile"), warm_start_steps=0,
                  ppo_steps=0, init_from=str(source))
    cfg = TrainSkillConfig(**{**{f: getattr(cfg, f) for f in cfg.__dataclass_fields__},
                              "env": SkillEnvConfig(skill="place", depth_size=64,
                                                    definitions="habitat")})
    train_skill(cfg)
    wide, payload = load_skill_policy(tmp_path / "mobile" / "last.pt")
    assert wide.action_dim == 11 and payload["config"]["env"]["definitions"] == "habitat"
    torch.manual_seed(0)
    obs = {"depth": torch.rand(1, 1, 32, 32, 1), "sensors": torch.randn(1, 1, 24),
           "option": torch.eye(4)[None, None, 3]}
    starts = torch.ones(1, 1, dtype=torch.bool)
    with torch.no_grad():
        a, _, _ = src(obs, torch.zeros(1, 1, 8), starts, src.initial_state(1))
        b, _, _ = wide(obs, torch.zeros(1, 1, 11), starts, wide.initial_state(1))
    at = [skill_action_index("place", 11).index(i) for i in skill_action_index("place", 8)]
    torch.testing.assert_close(b[..., at], a)
    assert (wide.log_std[at] == src.log_std).all()


def test_train_skill_runs_on_the_engine_config_and_parses_its_old_spellings():
    """The collection's settings are one EngineConfig (the engine's pool, no second vector
    env); the flags train-skill had before still parse onto it."""
    from when2ask_manip.cli import build_parser
    from when2ask_manip.engine import EngineConfig

    def parsed(*flags: str) -> EngineConfig:
        from when2ask_manip.config_args import config_from_args

        args = build_parser("train-skill").parse_args(["train-skill", *flags])
        return config_from_args(TrainSkillConfig, args).engine

    assert TrainSkillConfig().engine.num_envs == 4
    old = parsed("--num-envs", "8", "--engine-workers", "3", "--threads", "1",
                 "--engine-backend", "local")
    assert (old.num_envs, old.workers, old.torch_threads) == (8, 3, 1)
    assert parsed("--no-subprocess").workers == 0
    assert parsed("--engine.workers", "1", "--engine.num-envs", "2") == EngineConfig(
        num_envs=2, workers=1)
    with pytest.raises(ValueError, match="engine.groups=2 is not allowed"):
        TrainSkillConfig(engine=EngineConfig(groups=2))
