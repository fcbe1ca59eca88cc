"""The free-form reader on MiniGrid: every room's test-seed observations in free-form words,
read (or passed as written), answered by the tuned planner, checked against the expert rule."""

from __future__ import annotations

import argparse
import random
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.mediator.tasks.minigrid.free_facts import free_grid_facts, read_free_grid_facts
from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask, grid_planner
from when2ask_manip.mediator.tasks.minigrid.translator import candidates, expert_plan
from when2ask_manip.mediator.tasks.minigrid.tuning import collect_observations
from when2ask_manip.minigrid.rooms import TASKS, TEST_SEEDS


@dataclass(frozen=True)
class FreeFactsEvalArgs:
    """The script's settings (its flags)."""

    wordings: int = setting(3, low=1)  # free-form wordings per observation
    # free: the reader first; raw: the planner reads the words as written (its skill list from
    # the translator's facts)
    reading: str = setting("free", choices=("free", "raw"))
    seed: int = setting(0, low=0)  # the wordings' random seed
    out: str = "docs/records/free_facts/minigrid_free.json"  # the report's JSON


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    add_config_args(p, FreeFactsEvalArgs, check_bounds=True)
    a = p.parse_args()
    rng = random.Random(a.seed)
    report: dict = {"reading": a.reading, "wordings": a.wordings, "seed": a.seed, "rooms": {}}
    total = Counter()
    for room in TASKS:
        planner = grid_planner(MiniGridTask(room))
        counts, misses = Counter(), []
        for facts in collect_observations(room, TEST_SEEDS, explore_p=0.0):
            for k in range(a.wordings):
                words = free_grid_facts(facts, rng, negations=k % 3, off_task=(k + 1) % 2)
                try:
                    read = read_free_grid_facts(words) if a.reading == "free" else words
                except ValueError as err:
                    counts["refused"] += 1
                    misses.append({"words": words, "refused": str(err)})
                    continue
                skills = candidates(read if a.reading == "free" else facts)
                got = planner(read, None, skills).option
                ok = got == expert_plan(facts)
                counts["correct" if ok else "wrong"] += 1
                if not ok:
                    misses.append({"words": words, "read": read, "expected": expert_plan(facts),
                                   "answered": got})
        n = sum(counts.values())
        report["rooms"][room] = {"n": n, **counts, "accuracy": counts["correct"] / n,
                                 "misses": misses[:5]}
        total.update(counts)
        print(room, dict(counts), f"{counts['correct'] / n:.1%}", flush=True)
    n = sum(total.values())
    report.update(n=n, **total, accuracy=total["correct"] / n)
    print(f"all rooms: {total['correct']}/{n} = {total['correct'] / n:.1%}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(a.out), report)


if __name__ == "__main__":
    main()
