"""The Pick&Place mediator MDP: its config, spaces and the one-process gym env (PickPlaceTask's)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.mediator.mdp import check_action as check_task_action
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.tasks.pickplace.core import OPTIONS
from when2ask_manip.mediator.tasks.pickplace.task import PickPlaceTask
from when2ask_manip.mediator.tasks.pickplace.translator import TRANSLATOR_PHRASINGS
from when2ask_manip.options import Option
from when2ask_manip.planner.vocabulary import FACTS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.executor import OnStep
from when2ask_manip.skills.names import SKILL_DEFINITIONS
from when2ask_manip.specs import SPLIT_SIZES
from when2ask_manip.task import SENSOR_DIM

MODES = ("ask", "options")
# A planner is anything that maps (facts, current option) to a result with an .option (and,
# for the cost record, .to_dict()): when2ask_manip.planner.Planner, or a stand-in in tests.
PlanFn = Callable[[list[str], Option | None], Any]
@dataclass(frozen=True)
class MediatorConfig(TaskMediatorConfig):
    """The Pick&Place mediator MDP's knobs: the asking protocol's (penalty, frames,
    option_status, ask_on_termination, keep_unless_changed, mark_forced;
    task_env.TaskMediatorConfig) and these."""

    depth_size: int = setting(64, low=1)  # side of the head depth frames the asking policy sees
    render_size: int = 0  # side of the rendered depth the skills read (0: depth_size); the
    # asking policy's frames are block-averaged from it
    split: str = setting("train", choices=tuple(SPLIT_SIZES))  # episode specs
    spec_pool: int = setting(0, low=0)  # unseeded resets draw from the split's first N
    # specs (0: all; PickPlaceConfig.spec_pool)
    max_episode_steps: int = setting(1500, low=1)  # PickPlaceEnv horizon
    mode: str = setting("ask", choices=MODES)  # "ask": {keep, ask the planner}; "options":
    # pick the option, no LLM (Never)
    # whose definitions the skills follow (the scripted experts and Navigate's recorded
    # success): "benchmark" or "habitat" (skills/skill_env.py; set by --skill-rules)
    skill_definitions: str = setting("benchmark", choices=SKILL_DEFINITIONS)
    translator_noise: float = setting(0.0, low=0, high=1)  # p: at each step each fact is,
    # with probability p, dropped or replaced by its negation (translator.py: noisy_facts;
    # seeded by the episode), for the planner, OnChange and the info alike
    # how the translator words the facts: "vocabulary" (its own phrasings) or a free-form set
    # of free_phrasings.TEMPLATES (translator.py: paraphrased_facts; after the noise)
    translator_phrasing: str = setting("vocabulary", choices=TRANSLATOR_PHRASINGS)
    # reset seeds of the episodes whose record keeps every env step's action and each ask
    # (record["replay"]): a faithful video of the run that made it (replay.py)
    replay_seeds: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        # a tuple whatever it came as (a JSON-read config gives a list), so that it compares
        # and hashes as the default does
        object.__setattr__(self, "replay_seeds", tuple(self.replay_seeds))
        check_fields(self)
        bad = [s for s in self.replay_seeds if not isinstance(s, int) or s < 0]
        if bad:
            raise ValueError(f"replay_seeds={self.replay_seeds!r} is not allowed: {bad!r} are "
                             "not reset seeds; give integers >= 0")
        if self.spec_pool > SPLIT_SIZES[self.split]:
            raise ValueError(f"spec_pool={self.spec_pool!r} is not allowed for split "
                             f"{self.split!r}; use 0 (all) or at most "
                             f"{SPLIT_SIZES[self.split]}")
        r = self.render_size
        if r < 0 or r % self.depth_size:
            raise ValueError(f"render_size={r!r} is not allowed; use 0 (render at depth_size) "
                             f"or a multiple of depth_size={self.depth_size}")

    @property
    def render(self) -> int:
        """The rendered depth side."""
        return self.render_size or self.depth_size


def check_action(mode: str, action) -> None:
    """Raises naming the bad action and the allowed ones (Pick&Place's options)."""
    check_task_action(mode, action, OPTIONS)


def observation_space(config: MediatorConfig) -> spaces.Dict:
    c = config
    keys = {
        "depth": spaces.Box(0.0, 1.0, (c.frames, c.depth_size, c.depth_size), np.float32),
        "sensors": spaces.Box(-10.0, 10.0, (c.frames * SENSOR_DIM,), np.float32),
        "option": spaces.Box(0.0, 1.0, (len(OPTIONS) + 1,), np.float32),
    }
    if c.option_status:  # (termination test passed, option steps / time limit)
        keys["status"] = spaces.Box(0.0, 1.0, (2,), np.float32)
    if c.fact_input:  # (the facts now, the facts at the last ask), multi-hot over FACTS
        keys["facts"] = spaces.Box(0.0, 1.0, (2 * len(FACTS),), np.float32)
    if c.mark_forced:  # 1 where the next decision is forced (forced_decision)
        keys["forced"] = spaces.Box(0.0, 1.0, (1,), np.float32)
    return spaces.Dict(keys)


def action_space(config: MediatorConfig) -> spaces.Discrete:
    return spaces.Discrete(2 if config.mode == "ask" else len(OPTIONS))


class MediatorEnv(TaskMediatorEnv):
    """The Pick&Place mediator MDP (task_env.TaskMediatorEnv over PickPlaceTask, whose core
    is MediatorCore). Observation: stacked depth (frames, S, S) and sensors (frames * 24),
    and the current option one-hot (5: none + 4 options); with option_status, also the
    option's termination test and elapsed share of its time limit (2). Action: 0 = keep the
    option, 1 = ask the planner.

    On ask, the translator describes the state, the planner answers; a new option starts after
    Reset Arm. Reward = stage rewards (1, 1, 5) - penalty * [ask and the option did not change]
    (paper eq. 1). Episodes end as PickPlaceEnv's do, or when an option exceeds its time limit.

    In mode "options" (the Never baseline) the action is the option itself (Discrete(4), in
    Option order), no planner is consulted, and the reward is the stage rewards alone.

    One env in this process, skills included; `vec_env.VecMediatorEnv` runs many (the same
    MediatorCore in worker processes, the learned actor batched here).
    """

    def __init__(self, planner: PlanFn | None, config: MediatorConfig | None = None,
                 skills: dict[Option, Skill] | None = None) -> None:
        super().__init__(PickPlaceTask(skills, on_step=self._on_step), planner,
                         config or MediatorConfig())
        self.skills = self.core.executor.skills  # each option's Skill (the task's default)
        # Called after every PickPlaceEnv step (Reset Arm steps included) with (env, the
        # option's label, the step's reward, its info), e.g. to record video.
        self.on_env_step: OnStep | None = None

    def _on_step(self, env, label, reward, info) -> None:
        if self.on_env_step is not None:
            self.on_env_step(env, label, reward, info)
