"""A PPO smoke run of the asking policy: trains, checkpoints atomically, resumes, reloads."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.checkpoint import WhenToAskMediator, mediator_sizes
from when2ask_manip.mediator.ppo import PPOConfig
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.shipped import shipped_policy
from when2ask_manip.mediator.tasks.pickplace.train import TrainMediatorConfig, train_mediator

ONE_ENV = EngineConfig(num_envs=1, workers=0)
TINY = PPOConfig(n_steps=64, batch_size=32)  # two 64-step rollouts in a 128-step run
SMALL = MediatorConfig(depth_size=32, ask_on_termination=True)  # 32-pixel frames


def test_ppo_smoke_run_resumes_and_reloads(tmp_path):
    config = TrainMediatorConfig(total_steps=128, engine=ONE_ENV, ppo=TINY,
                                 mediator=SMALL, out_dir=str(tmp_path), checkpoint_every=64)
    meta = train_mediator(config)
    assert meta["steps"] >= 128 and (tmp_path / "last.zip").is_file()
    resumed = train_mediator(TrainMediatorConfig(**{**config.__dict__, "total_steps": 192,
                                                    "resume": True}))
    assert 192 <= resumed["steps"] < 128 + 192  # continued, not restarted
    payload = torch.load(tmp_path / "asking_policy.pt", weights_only=True)
    assert payload["kind"] == "when2ask_asking_policy" and payload["step"] == resumed["steps"]
    assert mediator_sizes(payload) == {"depth_size": 32, "render_size": 0, "option_status": False,
                                       "fact_input": False, "mark_forced": False,
                                       "keep_unless_changed": False, "decide_every": 0}
    assert json.loads((tmp_path / "run_config.json").read_text())["total_steps"] == 192
    mediator = WhenToAskMediator(tmp_path / "asking_policy.pt")
    obs = {"depth": np.zeros((5, 32, 32), np.float32), "sensors": np.zeros(120, np.float32),
           "option": np.eye(5, dtype=np.float32)[0]}
    assert mediator.act(obs, {}) in (0, 1)
    assert isinstance(json.loads((tmp_path / "curves.json").read_text()), list)
    assert (tmp_path / "curves.png").is_file()
    diag = json.loads((tmp_path / "diagnostics.json").read_text())
    # one row a rollout (64 steps each), kept across the resume
    assert [r["step"] for r in diag] == list(range(64, resumed["steps"] + 1, 64))
    for r in diag:  # every free decision of the rollout is an ask or a keep, changed or not
        free = sum(r[f"{a}_{w}_n"] for a in ("ask", "keep") for w in ("changed", "unchanged"))
        assert free == round((1 - r["forced_share"]) * 64) > 0


def test_linear_entropy_schedule_anneals_each_update_to_zero_at_the_end(tmp_path):
    from stable_baselines3 import PPO

    from when2ask_manip.mediator.ppo import entropy_schedule

    assert entropy_schedule(PPOConfig(), 100) is None  # PPO keeps its own
    at = entropy_schedule(PPOConfig(ent_coef=0.02, ent_schedule="linear"), 100)
    assert [at(s) for s in (0, 50, 100, 150)] == pytest.approx([0.02, 0.01, 0.0, 0.0])
    config = TrainMediatorConfig(total_steps=128, engine=ONE_ENV, mediator=SMALL,
                                 ppo=PPOConfig(n_steps=64, batch_size=32, ent_coef=0.02,
                                               ent_schedule="linear"),
                                 out_dir=str(tmp_path))
    train_mediator(config)
    # the last update (after 128 of 128 steps) ran without the bonus; saved with the model
    assert PPO.load(tmp_path / "last.zip", device="cpu").ent_coef == 0.0
    with pytest.raises(ValueError, match="ent_schedule='cosine'"):
        PPOConfig(ent_schedule="cosine")


def test_marked_forced_decisions_train_the_masked_policy_and_load_back(tmp_path):
    from stable_baselines3 import PPO

    from when2ask_manip.mediator.policy import DecisionMaskedPolicy

    mediator = MediatorConfig(depth_size=32, ask_on_termination=True, keep_unless_changed=True,
                              mark_forced=True)
    config = TrainMediatorConfig(total_steps=64, engine=ONE_ENV, ppo=TINY, mediator=mediator,
                                 out_dir=str(tmp_path))
    train_mediator(config)
    assert isinstance(PPO.load(tmp_path / "last.zip", device="cpu").policy,
                      DecisionMaskedPolicy)
    payload = torch.load(tmp_path / "asking_policy.pt", weights_only=True)
    sizes = mediator_sizes(payload)
    assert sizes["mark_forced"] and sizes["keep_unless_changed"]
    obs = {"depth": np.zeros((5, 32, 32), np.float32), "sensors": np.zeros(120, np.float32),
           "option": np.eye(5, dtype=np.float32)[0], "forced": np.zeros(1, np.float32)}
    assert WhenToAskMediator(tmp_path / "asking_policy.pt").act(obs, {}) in (0, 1)


def test_never_baseline_trains_and_loads(tmp_path):
    from when2ask_manip.mediator.checkpoint import NeverMediator

    config = TrainMediatorConfig(total_steps=64, engine=ONE_ENV, ppo=TINY,
                                 mediator=SMALL, out_dir=str(tmp_path), method="never")
    assert (config.mediator.mode, config.mediator.ask_on_termination) == ("options", False)
    train_mediator(config)
    never = NeverMediator(tmp_path / "never_policy.pt")
    obs = {"depth": np.zeros((5, 32, 32), np.float32), "sensors": np.zeros(120, np.float32),
           "option": np.eye(5, dtype=np.float32)[0]}
    assert never.act(obs, {}) in (0, 1, 2, 3)

    with pytest.raises(ValueError, match="not a Never option policy"):
        NeverMediator(shipped_policy("when2ask"))


def test_held_out_validation_runs_the_argmax_policy_on_specs_training_never_draws(tmp_path):
    """val_every: the argmax policy on the held-out training specs before the first update,
    every val_every steps and at the end, in validation.json, training.json and curves.png;
    training then draws only from the other specs."""
    from dataclasses import replace

    from when2ask_manip.mediator.tasks.pickplace.validation import (
        TRAIN_SPEC_POOL,
        validation_schedule,
    )

    config = TrainMediatorConfig(total_steps=128, engine=ONE_ENV, ppo=TINY,
                                 mediator=replace(SMALL, max_episode_steps=150),
                                 skill_rules="gated", out_dir=str(tmp_path), val_every=64,
                                 val_episodes=2)
    assert config.mediator.spec_pool == TRAIN_SPEC_POOL == 900
    assert TrainMediatorConfig().mediator.spec_pool == 0  # without validation: every spec
    meta = train_mediator(config)
    rows = json.loads((tmp_path / "validation.json").read_text())
    assert [r["step"] for r in rows] == [0, 64, 128] and meta["validation"] == rows
    for r in rows:
        assert r["episodes"] == 2 and 0.0 <= r["stage3"] <= r["stage1"] <= 1.0
        assert r["interactions"] >= 1  # the forced first ask at least
    assert [o["spec_index"] for _, o in validation_schedule(102)][:2] == [900, 901]
    assert validation_schedule(102)[100][1]["spec_index"] == 900  # cycles over the 100
    assert (tmp_path / "curves.png").is_file()


def test_smoothed_curves_average_the_last_episodes():
    from when2ask_manip.mediator.trainer import smoothed_curves

    curves = [{"step": 64 * (k + 1), "episodes": n, "stage1": v, "stage2": v, "stage3": v,
               "interactions": 10 * v} for k, (n, v) in enumerate([(2, 0.0), (2, 1.0), (4, 0.5)])]
    sm = smoothed_curves(curves, window=4)
    assert sm["episodes"] == [2, 4, 8]
    assert sm["stage3"] == [0.0, 0.5, 0.5]  # the last rollout alone holds 4 episodes
    assert sm["interactions"][1] == 5.0


@pytest.mark.slow
def test_a_run_killed_in_a_rollout_resumes_without_losing_or_repeating_updates(tmp_path,
                                                                               monkeypatch):
    """Killed inside the second PPO update: the resume starts from the checkpoint taken after
    the first update, so steps and updates match an uninterrupted run, and the wall time in
    training.json covers both segments."""
    from stable_baselines3 import PPO

    base = dict(total_steps=192, engine=ONE_ENV, mediator=SMALL, checkpoint_every=64,
                ppo=PPOConfig(n_steps=64, batch_size=32, n_epochs=2))
    whole = train_mediator(TrainMediatorConfig(**base, out_dir=str(tmp_path / "whole")))
    assert (whole["steps"], whole["updates"]) == (192, 3 * 2)  # rollouts x epochs (SB3 counts)
    real_train, calls = PPO.train, []

    def killed_in_the_second(self):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt("killed")
        return real_train(self)

    monkeypatch.setattr(PPO, "train", killed_in_the_second)
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        train_mediator(TrainMediatorConfig(**base, out_dir=str(cut)))
    monkeypatch.setattr(PPO, "train", real_train)
    saved = json.loads((cut / "progress.json").read_text())
    assert (saved["steps"], saved["updates"]) == (64, 2)  # the checkpoint after update 1
    resumed = train_mediator(TrainMediatorConfig(**base, out_dir=str(cut), resume=True))
    assert (resumed["steps"], resumed["updates"]) == (whole["steps"], whole["updates"])
    assert resumed["wall_time_s"] > saved["wall_s"] > 0


def test_init_weights_widens_the_vector_layer_and_keeps_the_source_behaviour(tmp_path):
    """A policy without the option status starts a policy with it: same logits and values for
    any status, because the status columns start at zero."""
    import gymnasium as gym
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    from when2ask_manip.mediator.checkpoint import (
        init_weights,
        load_asking_policy,
        save_asking_policy,
    )
    from when2ask_manip.mediator.policy import POLICY_KWARGS
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, observation_space

    def fresh(status: bool):
        space = observation_space(MediatorConfig(depth_size=32, option_status=status))
        return MultiInputActorCriticPolicy(space, gym.spaces.Discrete(2), lambda _: 0.0,
                                           **POLICY_KWARGS), space

    source, _ = fresh(False)
    save_asking_policy(source, tmp_path / "src.pt", {}, 0, "test")
    source = load_asking_policy(tmp_path / "src.pt")[0]  # fp16-rounded, as shipped
    target, space = fresh(True)
    init_weights(target, tmp_path / "src.pt")
    obs = {k: torch.as_tensor(np.stack([s.sample() for _ in range(4)])) for k, s in
           space.spaces.items()}
    with torch.no_grad():
        old = source.get_distribution({k: v for k, v in obs.items() if k != "status"})
        new = target.get_distribution(obs)
        assert torch.allclose(old.distribution.logits, new.distribution.logits, atol=1e-5)
    # The new columns are trainable: they are zeros, not absent.
    weight = target.features_extractor.vector[0].weight
    assert weight.shape[1] == source.features_extractor.vector[0].weight.shape[1] + 2
    assert torch.count_nonzero(weight[:, -2:]) == 0
    with pytest.raises(ValueError, match="no such file"):
        init_weights(target, tmp_path / "missing.pt")
    # Narrowing is not a warm start: a wider source is refused, naming the tensor.
    save_asking_policy(target, tmp_path / "wide.pt", {}, 0, "test")
    with pytest.raises(ValueError, match="vector.0.weight has shape"):
        init_weights(fresh(False)[0], tmp_path / "wide.pt")


def test_the_shipped_training_command_parses_back_to_the_run_config():
    """scripts/ship_mediator.py writes the run's command line into the shipped JSON: parsed by
    train-mediator's own flags it gives the run's config again."""
    import argparse
    import importlib.util
    import shlex
    import sys
    from dataclasses import asdict
    from pathlib import Path

    from when2ask_manip.config_args import add_config_args, config_from_args

    path = Path(__file__).resolve().parents[4] / "scripts" / "ship_mediator.py"
    spec = importlib.util.spec_from_file_location("ship_mediator", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["ship_mediator"] = module  # its settings dataclass looks its module up
    spec.loader.exec_module(module)
    from when2ask_manip.mediator.tasks.pickplace.train import DERIVED

    config = TrainMediatorConfig(
        actor="learned", init_from="runs/a/asking_policy.pt", total_steps=262144,
        mediator=MediatorConfig(penalty=0.03, option_status=True, depth_size=32,
                                render_size=64, ask_on_termination=True),
        engine=EngineConfig(num_envs=32, workers=1))
    command = module.train_command(asdict(config))
    assert "--engine.num-envs 32 --engine.workers 1" in command
    assert command.startswith("when2ask-manip train-mediator ")
    assert "--mediator.option-status" in command and "--mediator.penalty 0.03" in command
    parser = argparse.ArgumentParser()
    add_config_args(parser, TrainMediatorConfig, exclude=DERIVED)
    parsed = config_from_args(TrainMediatorConfig, parser.parse_args(shlex.split(command)[2:]))
    assert parsed == config
    # A run config written before the nesting (flat, as the shipped JSONs' runs) gives the
    # same command, and its flat flags parse to the same config.
    flat = {**{k: v for k, v in asdict(config).items() if k not in ("engine", "mediator")},
            **asdict(config)["engine"], **asdict(config)["mediator"]}
    assert module.train_command(flat) == command
    old = ("--actor learned --penalty 0.03 --option-status --depth-size 32 --render-size 64 "
           "--num-envs 32 --workers 1 --total-steps 262144 --init-from runs/a/asking_policy.pt")
    assert config_from_args(TrainMediatorConfig, parser.parse_args(old.split())) == config
    never = TrainMediatorConfig(method="never")  # its mode follows the method, in the command too
    assert "mode" not in module.train_command(asdict(never))
