"""The MiniGrid tasks for the mediator: a locked room, its translator and scripted options."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from when2ask_manip.mediator.task_env import SkillTask, TaskSkill
from when2ask_manip.mediator.tasks.minigrid.options import GridSkill, option_names
from when2ask_manip.mediator.tasks.minigrid.translator import (
    FACT_VOCABULARY,
    candidates,
    translate,
)
from when2ask_manip.minigrid.names import (
    OPTIONS_VERSIONS,
    TASK_PREFIX,
    parse_task_name,
    task_name,
)
from when2ask_manip.minigrid.rooms import (
    AGENT,
    MAX_ROOM,
    TASKS,
    TEST_SEEDS,
    TRAIN_SEEDS,
    UNSEEN,
    LockedRoomEnv,
)

ADAPTER_DIR = "planner/minigrid_lora_v1"  # under assets/: the planner's MiniGrid adapter


def shipped_grid_policy(room: str, options_version: int = 1) -> Path:
    """Where a room's asking policy ships (what evaluate --task ... --method when2ask loads):
    <room>.pt, trained with the version-1 options; <room>-v2.pt with version 2's."""
    from when2ask_manip.paths import assets_dir

    return assets_dir() / "checkpoints" / "minigrid" / \
        f"{task_name(room, options_version).removeprefix(TASK_PREFIX)}.pt"


def prompt_name(room: str, tuned: bool) -> str:
    """The planner's prompt file for a room (tuned: the adapter's, without examples)."""
    return f"minigrid_{room.replace('-', '_')}_{'tuned_' if tuned else ''}v1"


@dataclass
class MiniGridTask(SkillTask):
    """One of the five rooms (`room`, a key of minigrid.rooms.TASKS) as a mediator task."""

    room: str
    options_version: int = 1  # the scripted options' version (skills.grid_options.GridSkill)
    options: tuple[str, ...] = field(default_factory=option_names)
    frame_shape: tuple[int, ...] = (4, MAX_ROOM, MAX_ROOM)
    test_seeds: tuple[int, ...] = tuple(TEST_SEEDS)
    train_seeds: range = TRAIN_SEEDS
    fact_vocabulary: tuple[str, ...] = FACT_VOCABULARY

    def __post_init__(self) -> None:
        if self.room not in TASKS:
            raise ValueError(f"room={self.room!r} is not allowed; use one of {sorted(TASKS)}")
        if self.options_version not in OPTIONS_VERSIONS:
            raise ValueError(f"options_version={self.options_version!r} is not allowed; use "
                             f"one of {list(OPTIONS_VERSIONS)}")
        self.name = task_name(self.room, self.options_version)

    @classmethod
    def from_name(cls, name: str) -> MiniGridTask:
        room, version = parse_task_name(name)
        return cls(room, options_version=version)

    def make_env(self) -> LockedRoomEnv:
        return LockedRoomEnv(self.room)

    def frame(self, env: gym.Env, obs: np.ndarray) -> np.ndarray:
        # (W, H, 4) IDs in [-1, 10] -> (4, H, W) in [0, 1]; unseen cells are 0
        return ((obs.astype(np.float32) - UNSEEN) / (AGENT - UNSEEN)).transpose(2, 1, 0)

    def facts(self, env: gym.Env) -> list[str]:
        return translate(env)

    def candidates(self, facts: list[str]) -> list[str]:
        return candidates(facts)

    def make_skill(self, option: str) -> TaskSkill:
        return GridSkill(option, self.options_version)

    def prompt(self, tuned: bool = True) -> str:
        return prompt_name(self.room, tuned)


def grid_planner(task: MiniGridTask, tuned: bool = True, model=None, threads: int | None = None):
    """The planner of a MiniGrid task: the bundled SmolLM2 choosing among the skills the facts
    allow, with the shipped MiniGrid adapter and its prompt (tuned), or few-shot (not)."""
    from when2ask_manip.paths import assets_dir
    from when2ask_manip.planner.choice_planner import ChoicePlanner, ChoicePrompt

    adapter = assets_dir() / ADAPTER_DIR
    if tuned and model is None and not (adapter / "adapter_config.json").is_file():
        raise FileNotFoundError(f"no MiniGrid planner adapter at {adapter}; tune one with "
                                "scripts/tune_minigrid_planner.py or pass tuned=False")
    return ChoicePlanner(ChoicePrompt.load(task.prompt(tuned)), model,
                         adapter=str(adapter) if tuned else None, threads=threads)
