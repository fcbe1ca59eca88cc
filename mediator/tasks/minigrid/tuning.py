"""The MiniGrid planner's adapter: observations from training seeds, labelled by the expert
rule, a LoRA tuned on them, and the held-out check."""

from __future__ import annotations

import random
from pathlib import Path

from when2ask_manip.mediator.tasks.minigrid.options import GridSkill
from when2ask_manip.mediator.tasks.minigrid.task import prompt_name
from when2ask_manip.mediator.tasks.minigrid.translator import candidates, expert_plan, translate
from when2ask_manip.minigrid.rooms import TASKS, TRAIN_SEEDS, LockedRoomEnv
from when2ask_manip.planner.choice_planner import ChoicePrompt
from when2ask_manip.planner.finetune import FinetuneConfig, prompt_rows, tune_rows


def collect_observations(task: str, seeds: range | list[int], explore_p: float = 0.2,
                         seed: int = 0) -> list[list[str]]:
    """Distinct fact lists met in episodes on `seeds` whose skill is the expert rule's, or with
    probability `explore_p` per step a random available one (wrong keys, early doors, ...)."""
    rng = random.Random(seed)
    seen: dict[tuple[str, ...], None] = {}
    for s in seeds:
        env = LockedRoomEnv(task)
        env.reset(seed=s)
        skill, over = None, False
        while not over:
            facts = translate(env)
            seen.setdefault(tuple(facts), None)
            name = expert_plan(facts)
            if rng.random() < explore_p:
                name = rng.choice(candidates(facts))
            if skill is None or name != skill.name:
                skill = GridSkill(name)
                skill.start(env)
            _, _, terminated, truncated, _ = env.step(skill.act(env))
            over = terminated or truncated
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
