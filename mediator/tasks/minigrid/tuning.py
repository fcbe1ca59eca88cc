"""The MiniGrid planner's adapter: observations from training seeds, labelled by the expert
rule, a LoRA tuned on them, and the held-out check."""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.mediator.baselines import AlwaysMediator
from when2ask_manip.mediator.evaluate import run_episode
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask, prompt_name
from when2ask_manip.mediator.tasks.minigrid.translator import candidates, expert_plan
from when2ask_manip.minigrid.rooms import TASKS, TRAIN_SEEDS
from when2ask_manip.planner.choice_planner import ChoicePrompt
from when2ask_manip.planner.finetune import FinetuneConfig, prompt_rows, tune_rows


@dataclass
class _Answer:
    """A planner answer from the exploring expert rule (collect_observations)."""

    option: str


def collect_observations(task: str, seeds: range | list[int], explore_p: float = 0.2,
                         seed: int = 0) -> list[list[str]]:
    """Distinct fact lists met in episodes on `seeds` whose skill is the expert rule's, or with
    probability `explore_p` per step a random available one (wrong keys, early doors, ...):
    Always on the task's mediator env with that rule as its planner, each step's facts read
    where the planner is asked."""
    rng = random.Random(seed)
    seen: dict[tuple[str, ...], None] = {}

    def explore(facts: list[str], option: str | None, allowed: list[str]) -> _Answer:
        seen.setdefault(tuple(facts), None)
        name = expert_plan(facts)
        if rng.random() < explore_p:
            name = rng.choice(allowed)
        return _Answer(name)

    env = TaskMediatorEnv(MiniGridTask(task), explore)
    for s in seeds:
        run_episode(env, AlwaysMediator(), seed=s)
    env.close()
    return [list(f) for f in seen]


def accuracy(planner, observations: list[list[str]]) -> tuple[float, list[tuple]]:
    """Share of observations where the planner answers the expert rule's skill, and the misses
    (facts, expected, answered)."""
    misses = []
    for facts in observations:
        got = planner(facts, None, candidates(facts)).option
        if got != expert_plan(facts):
            misses.append((facts, expert_plan(facts), got))
    return 1 - len(misses) / max(1, len(observations)), misses


def tune_grid_adapter(out_dir: Path, seeds_per_task: int = 300,
                      config: FinetuneConfig | None = None, log=print) -> dict:
    """One LoRA adapter of the bundled model for all five tasks (each with its tuned prompt),
    on the distinct observations of `seeds_per_task` training episodes per task."""
    from when2ask_manip.planner.local_model import LocalModel

    config = config or FinetuneConfig(template="minigrid_*_tuned_v1", steps=300)
    pairs, facts_used = [], []
    for task in TASKS:
        prompt = ChoicePrompt.load(prompt_name(task, tuned=True))
        observations = collect_observations(task, TRAIN_SEEDS[:seeds_per_task])
        log(f"{task}: {len(observations)} distinct observations")
        for facts in observations:
            pairs.append((prompt.messages(facts, candidates(facts)), expert_plan(facts)))
            facts_used.append([task, facts])
    lm = LocalModel(dtype="float32")
    rows = prompt_rows(lm, pairs)
    return tune_rows(lm, rows, out_dir, config, facts_used,
                     {"seeds_per_task": seeds_per_task, "tasks": list(TASKS)}, log)
