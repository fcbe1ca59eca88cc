"""Pick&Place's training of the asking policy (When2Ask) or the Never baseline: its config, the
rollout engine on the training specs and the policy's export; the loop is mediator/trainer.py's."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from when2ask_manip.config_args import config_from_dict, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.methods import LEARNED, RUN_FILES
from when2ask_manip.mediator.ppo import make_ppo
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE
from when2ask_manip.mediator.tasks.pickplace.validation import TRAIN_SPEC_POOL, validation_schedule
from when2ask_manip.mediator.trainer import TrainConfig, start_run, train_run
from when2ask_manip.mediator.validation import HeldOutValidation
from when2ask_manip.paths import git_sha
from when2ask_manip.skills.names import (
    ACTORS,
    SKILL_RULES,
    skill_rule_definitions,
    skill_rule_gates,
)

# TrainMediatorConfig's fields that no flag sets: the run's own choices (the training specs,
# the MDP's mode, which its method decides).
DERIVED = ("mediator.split", "mediator.mode", "mediator.skill_definitions",
           "mediator.spec_pool")


@dataclass(frozen=True)
class TrainMediatorConfig(TrainConfig):
    """One training run of the asking policy (TrainConfig's settings, Pick&Place's own)."""

    # the rollout engine: 16 mediator envs, 2 workers, 2 torch threads here (learned skills, PPO)
    engine: EngineConfig = EngineConfig(num_envs=16)
    # the mediator MDP it trains in (eq. 1's penalty, the asking policy's frames and the
    # render the skills read, the option status, asks at termination: on, as the authors'
    # code), on the training specs; its mode follows `method`, its skill definitions
    # `skill_rules` (DERIVED)
    mediator: MediatorConfig = MediatorConfig(ask_on_termination=True)
    # when2ask: learn when to ask the LLM; never: pick options, no LLM
    method: str = setting("when2ask", choices=LEARNED)
    # skills: the scripted experts or the shipped learned checkpoints
    actor: str = setting("scripted", choices=ACTORS)
    # the skills' regime (SKILL_RULES: gated, network or habitat)
    skill_rules: str = setting(EXPERIMENT_SKILL_RULE, choices=tuple(SKILL_RULES))
    init_from: str = ""  # start from this policy's weights (asking_policy.pt or a PPO .zip);
    # inputs it lacks (e.g. the option status) start with zero weight

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.mediator.split != "train":  # models are chosen on the training specs only
            raise ValueError(f"mediator.split={self.mediator.split!r} is not allowed: the "
                             "asking policy trains on the training specs")
        # The MDP's mode follows the method (Never picks options, no LLM, so it never asks).
        never = self.method == "never"
        # The skills' definitions follow the regime (habitat: habitat-lab's).
        object.__setattr__(self, "mediator", replace(
            self.mediator, mode="options" if never else "ask",
            ask_on_termination=self.mediator.ask_on_termination and not never,
            skill_definitions=skill_rule_definitions(self.skill_rules),
            spec_pool=TRAIN_SPEC_POOL if self.val_every else 0))


def make_training_env(config: TrainMediatorConfig, planner=None, mediator=None):
    """The rollout engine on the training specs (or on `mediator`, the validation's), with
    `planner` or a new one in this process (none for Never)."""
    from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
    from when2ask_manip.planner import Planner, PlannerConfig

    never = config.method == "never"
    if planner is None and not never:
        planner = Planner(PlannerConfig(threads=config.engine.torch_threads))
    nav_gate, pick_gate = skill_rule_gates(config.skill_rules)
    # SB3 reseeds it with PPO's seed (episode k of env training: reset seed seed + k).
    return VecMediatorEnv(None if never else planner.plan, mediator or config.mediator,
                          actor=config.actor, engine=config.engine, seed=config.seed,
                          plan_many=None if never else planner.plan_many,
                          nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)


def train_mediator(config: TrainMediatorConfig) -> dict:
    """Trains (or resumes) PPO; writes last.zip atomically, curves.json and curves.png."""

    from when2ask_manip.mediator.policy import POLICY_KWARGS

    out = start_run(config)
    venv = make_training_env(config)
    validate = None
    if config.val_every:  # an engine of its own, sharing the training env's planner
        planner = getattr(venv.planner, "__self__", None)  # the bound Planner.plan's owner
        every_spec = replace(config.mediator, spec_pool=0)  # so the held-out ones can be named
        validate = HeldOutValidation(lambda: make_training_env(config, planner, every_spec),
                                     validation_schedule(config.val_episodes))

    def new_model():
        model = make_ppo(venv, config.ppo, config.seed, POLICY_KWARGS, out)
        if config.init_from:
            from when2ask_manip.mediator.checkpoint import init_weights

            init_weights(model.policy, config.init_from)
        return model

    return train_run(config, venv, new_model, lambda m: export_policy(m, config, out),
                     f"train {config.method}", validate)


def export_policy(model, config: TrainMediatorConfig, out: Path) -> str:
    """Writes the run's policy as a self-describing checkpoint (asking_policy.pt, or
    never_policy.pt for Never) next to last.zip; returns the git sha recorded in it."""
    from when2ask_manip.mediator.checkpoint import save_asking_policy

    sha = git_sha()
    save_asking_policy(model.policy, out / RUN_FILES[config.method], asdict(config),
                       int(model.num_timesteps), sha)
    return sha


def export_run(out_dir: str | Path, config: TrainMediatorConfig | None = None) -> Path:
    """The self-describing policy of a run folder from its last.zip (for a run stopped before
    the end by code that wrote the policy only there); `config` defaults to the run's
    run_config.json."""
    from stable_baselines3 import PPO

    out = Path(out_dir)
    if config is None:
        config = config_from_dict(TrainMediatorConfig,
                                  json.loads((out / "run_config.json").read_text()))
    export_policy(PPO.load(out / "last.zip", device="cpu"), config, out)
    return out / RUN_FILES[config.method]
