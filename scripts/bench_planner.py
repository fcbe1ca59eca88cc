"""Benchmarks the local planner: uncached ms/query of the default path vs plain transformers."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting

# name -> (LocalModel flags, scoring): the default path, and the three it improves on.
VARIANTS = {"default": ({}, "branch"),  # packed bf16 linears, lean forward, branch scoring
            "sequence": ({}, "sequence"),  # the same, scoring every answer token
            "hf_packed": ({"lean": False}, "sequence"),  # transformers' forward, packed linears
            "hf_unpacked": ({"lean": False, "pack": False}, "sequence")}  # plain transformers


def _stats(ms: list[float]) -> dict:
    return {"mean_ms": float(np.mean(ms)), "p95_ms": float(np.percentile(ms, 95))}


def bench_planner(threads: int | None = None, rounds: int = 2) -> dict:
    """Scores every planner-eval query with the shipped adapter, alternating query by query
    between the VARIANTS so that all see the same machine load; the median per-query ratio to
    a reference is the figure that survives noise. Also reports whether every variant chose
    the same option and whether the "sequence" variants gave bit-identical scores."""
    from when2ask_manip.planner.evaluate import eval_queries
    from when2ask_manip.planner.local_model import LocalModel
    from when2ask_manip.planner.planner import OPTION_NAMES, shipped_adapter
    from when2ask_manip.planner.prompts import FEW_SHOT_TEMPLATE, TUNED_TEMPLATE, PromptTemplate

    adapter = shipped_adapter()
    models = {name: LocalModel(adapter=adapter, threads=threads, **flags)
              for name, (flags, _) in VARIANTS.items()}
    template = PromptTemplate.load(TUNED_TEMPLATE if adapter else FEW_SHOT_TEMPLATE)
    messages = [template.messages(facts) for facts, _, _ in eval_queries()]
    times: dict[str, list[float]] = {name: [] for name in models}
    same_choice = same_scores = True
    for model in models.values():  # the prefix's KV cache is built once, outside timing
        model.score(messages[0], OPTION_NAMES)
    for _ in range(rounds):
        for m in messages:
            scores = {}
            for name, model in models.items():
                start = time.perf_counter()
                scores[name], _ = model.score(m, OPTION_NAMES, VARIANTS[name][1])
                times[name].append(1e3 * (time.perf_counter() - start))
            same_choice &= len({int(np.argmax(s)) for s in scores.values()}) == 1
            same_scores &= all(s == scores["sequence"] for name, s in scores.items()
                               if VARIANTS[name][1] == "sequence")
    default = np.array(times["default"])
    return {"queries": len(messages) * rounds, "threads": threads, "adapter": adapter,
            **{name: _stats(ms) for name, ms in times.items()},
            **{f"default_over_{name}_median": float(np.median(default / np.array(ms)))
               for name, ms in times.items() if name != "default"},
            "choices_identical": bool(same_choice),
            "sequence_scores_identical": bool(same_scores)}


@dataclass(frozen=True)
class BenchPlannerArgs:
    """The benchmark's settings (its flags)."""

    threads: int | None = setting(None, low=1)  # torch threads (None: torch's)
    rounds: int = setting(2, low=1)  # passes over the 76 queries
    out: Path = Path("results/bench_planner.json")  # the figures' JSON


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, BenchPlannerArgs, check_bounds=True, types={"out": Path})
    args = parser.parse_args()
    result = bench_planner(threads=args.threads, rounds=args.rounds)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
