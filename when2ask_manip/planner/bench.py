"""Benchmarks the local planner's uncached query latency against an unpacked reference."""

from __future__ import annotations

import time

import numpy as np


def _stats(ms: list[float]) -> dict:
    return {"mean_ms": float(np.mean(ms)), "p95_ms": float(np.percentile(ms, 95))}


def bench_planner(threads: int | None = None, rounds: int = 2) -> dict:
    """Scores every planner-eval query with the shipped adapter, alternating query by query
    between the default model (bf16 linears prepacked) and the same weights unpacked, so that
    both see the same machine load; the ratio of the two is the figure that survives noise."""
    from when2ask_manip.planner.evaluate import eval_queries
    from when2ask_manip.planner.local_model import LocalModel
    from when2ask_manip.planner.planner import OPTION_NAMES, shipped_adapter
    from when2ask_manip.planner.prompts import FEW_SHOT_TEMPLATE, TUNED_TEMPLATE, PromptTemplate

    adapter = shipped_adapter()
    models = {"packed": LocalModel(adapter=adapter, threads=threads),
              "unpacked": LocalModel(adapter=adapter, threads=threads, pack=False)}
    template = PromptTemplate.load(TUNED_TEMPLATE if adapter else FEW_SHOT_TEMPLATE)
    messages = [template.messages(facts) for facts, _, _ in eval_queries()]
    times: dict[str, list[float]] = {name: [] for name in models}
    same = True
    for model in models.values():  # the prefix's KV cache is built once, outside timing
        model.score(messages[0], OPTION_NAMES)
    for _ in range(rounds):
        for m in messages:
            scores = {}
            for name, model in models.items():
                start = time.perf_counter()
                scores[name], _ = model.score(m, OPTION_NAMES)
                times[name].append(1e3 * (time.perf_counter() - start))
            same &= scores["packed"] == scores["unpacked"]
    ratio = np.array(times["packed"]) / np.array(times["unpacked"])
    return {"queries": len(messages) * rounds, "threads": threads, "adapter": adapter,
            **{name: _stats(ms) for name, ms in times.items()},
            "packed_over_unpacked_median": float(np.median(ratio)),
            "scores_identical": bool(same)}
