"""Tunes the MiniGrid planner's LoRA adapter and checks it on held-out test-seed observations."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.mediator.tasks.minigrid.task import prompt_name
from when2ask_manip.mediator.tasks.minigrid.tuning import (
    accuracy,
    collect_observations,
    tune_grid_adapter,
)
from when2ask_manip.minigrid.rooms import TASKS, TEST_SEEDS, TRAIN_SEEDS
from when2ask_manip.planner.choice_planner import ChoicePlanner, ChoicePrompt
from when2ask_manip.planner.finetune import FinetuneConfig
from when2ask_manip.planner.local_model import LocalModel


@dataclass(frozen=True)
class TuneGridPlannerArgs:
    """The script's settings (its flags)."""

    out_dir: str = "assets/planner/minigrid_lora_v1"  # where the adapter is written
    seeds_per_task: int = setting(300, low=1)  # training-seed observations per room
    steps: int = setting(120, low=1)  # fine-tuning steps
    top_layers: int = setting(8, low=1)  # the model's top layers the adapter tunes
    check_only: bool = False  # only the held-out check
    report: str = "docs/records/minigrid/planner_check.json"  # the check's JSON


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    add_config_args(p, TuneGridPlannerArgs, check_bounds=True)
    a = p.parse_args()
    if not a.check_only:
        config = FinetuneConfig(template="minigrid_*_tuned_v1", steps=a.steps,
                                top_layers=a.top_layers, warmup_steps=min(20, a.steps // 5))
        print(tune_grid_adapter(Path(a.out_dir), a.seeds_per_task, config))
    report = {}
    base, tuned = LocalModel(None), LocalModel(None, adapter=a.out_dir)
    for task in TASKS:
        train = collect_observations(task, TRAIN_SEEDS[:a.seeds_per_task])
        test = collect_observations(task, TEST_SEEDS, explore_p=0.0)
        unseen = [f for f in test if f not in train]
        row = {"test_observations": len(test), "test_only": len(unseen)}
        for label, model, tuned_prompt in (("base", base, False), ("tuned", tuned, True)):
            planner = ChoicePlanner(ChoicePrompt.load(prompt_name(task, tuned_prompt)), model)
            acc, misses = accuracy(planner, test)
            acc_unseen, _ = accuracy(planner, unseen)
            row[label] = {"accuracy": acc, "accuracy_test_only": acc_unseen if unseen else None,
                          "misses": misses[:5]}
        print(task, {k: (v["accuracy"], v["accuracy_test_only"]) for k, v in row.items()
                     if isinstance(v, dict)}, flush=True)
        report[task] = row
    Path(a.report).parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(a.report), report)


if __name__ == "__main__":
    main()
