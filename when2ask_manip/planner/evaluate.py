"""planner-eval: accuracy, confusion and latency of a planner over every consistent situation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from when2ask_manip.options import Option
from when2ask_manip.planner.free_phrasings import TEMPLATES, free_queries
from when2ask_manip.planner.planner import Planner
from when2ask_manip.planner.vocabulary import (
    EVAL_PHRASINGS,
    PHRASINGS,
    consistent_situations,
    rephrase,
)


def eval_queries(phrasings: tuple[str, ...] = EVAL_PHRASINGS
                 ) -> list[tuple[list[str], Option, str]]:
    """(facts, right answer, phrasing) for every situation, in each phrasing and three fact
    orders (as listed, reversed, rotated by one), duplicates removed; a free-form phrasing
    (a key of free_phrasings.TEMPLATES) adds its own 320 lists."""
    allowed = sorted((*PHRASINGS, *TEMPLATES))
    unknown = [p for p in phrasings if p not in allowed]
    if unknown or not phrasings:
        raise ValueError(f"phrasings {list(phrasings)!r}: allowed are {allowed}, at least one")
    out, seen = [], set()
    for phrasing in (p for p in phrasings if p in TEMPLATES):
        out += [(facts, answer, phrasing) for facts, answer in free_queries(templates=phrasing)]
    for situation in consistent_situations():
        for phrasing in (p for p in phrasings if p in PHRASINGS):
            facts = rephrase(situation.facts, phrasing)
            for order in (facts, facts[::-1], facts[1:] + facts[:1]):
                if tuple(order) not in seen:
                    seen.add(tuple(order))
                    out.append((list(order), situation.answer, phrasing))
    return out


def _latency(values: list[float]) -> dict:
    return {"mean_ms": 1000 * float(np.mean(values)), "p95_ms": 1000 * float(
        np.percentile(values, 95))}


def evaluate_planner(planner: Planner, training_facts: set[tuple[str, ...]] | None = None,
                     phrasings: tuple[str, ...] = EVAL_PHRASINGS) -> dict:
    """Asks every query twice: first uncached (the cache is empty for it), then cached."""
    queries = eval_queries(phrasings)
    names = [o.value for o in Option]
    confusion = {t: dict.fromkeys(names, 0) for t in names}
    correct, uncached, cached = [], [], []
    by_phrasing: dict[str, list[bool]] = {p: [] for p in phrasings}
    unseen: list[bool] = []
    refused: list[list[str]] = []  # and as tuples, to skip them in the cached pass
    refused_keys: set[tuple[str, ...]] = set()
    for facts, answer, phrasing in queries:
        try:
            result = planner.plan(facts)
        except ValueError:  # the free-form reader refused a fact: wrong, never a guess
            if phrasing not in TEMPLATES:
                raise
            refused.append(facts)
            refused_keys.add(tuple(facts))
            correct.append(False)
            by_phrasing[phrasing].append(False)
            continue
        if result.cache_hit and phrasing not in TEMPLATES:
            raise RuntimeError("planner-eval needs an empty cache: give it a fresh cache file")
        if not result.cache_hit:  # free-form lists that read alike share one prompt
            uncached.append(result.latency_s)
        ok = result.option is answer
        correct.append(ok)
        by_phrasing[phrasing].append(ok)
        if training_facts is not None and tuple(facts) not in training_facts:
            unseen.append(ok)
        confusion[answer.value][result.option.value] += 1
    for facts, _, _ in queries:
        if tuple(facts) not in refused_keys:
            cached.append(planner.plan(facts).latency_s)
    report = {
        "n": len(queries), "accuracy": float(np.mean(correct)),
        "accuracy_by_phrasing": {p: float(np.mean(v)) for p, v in by_phrasing.items()},
        "confusion": confusion, "refused": len(refused), "refused_examples": refused[:5],
        "read_facts": planner.config.read_facts, "latency_uncached": _latency(uncached),
        "latency_cached": _latency(cached), "model": planner.model_name,
        "template": planner.template.name, "choice": planner.config.choice,
        "scoring": planner.scoring, "mode": planner.mode,
        "fallbacks": planner.fallbacks, "unconstrained_replies": planner.unconstrained_replies,
        "interactions": planner.interactions, "cache_hits": planner.cache_hits,
    }
    if training_facts is not None:
        report["n_unseen"] = len(unseen)
        report["accuracy_unseen"] = float(np.mean(unseen)) if unseen else None
    return report


def load_training_facts(adapter_dir: Path) -> set[tuple[str, ...]] | None:
    """The fact lists a shipped adapter was tuned on (written by the fine-tuning script)."""
    path = Path(adapter_dir) / "training_facts.json"
    if not path.is_file():
        return None
    return {tuple(f) for f in json.loads(path.read_text())}


def format_report(report: dict) -> str:
    names = [o.value for o in Option]
    width = max(len(n) for n in names)
    lines = [f"accuracy {report['accuracy']:.1%} over {report['n']} queries "
             f"({', '.join(f'{k}: {v:.1%}' for k, v in report['accuracy_by_phrasing'].items())})"]
    if report.get("accuracy_unseen") is not None:
        lines.append(f"accuracy on {report['n_unseen']} queries unseen in fine-tuning: "
                     f"{report['accuracy_unseen']:.1%}")
    if report.get("refused"):
        lines.append(f"refused by the free-form reader (counted wrong): {report['refused']}")
    lines.append(f"mode: {report['mode']}; fallbacks (no option named, the default kept and "
                 f"counted as its answer): {report['fallbacks']} of {report['n']} uncached asks")
    corner = "truth / chosen"
    lines.append(f"{corner:<{width}} " + " ".join(f"{n[:12]:>12}" for n in names))
    for t in names:
        lines.append(f"{t:<{width}} " + " ".join(f"{report['confusion'][t][n]:>12}"
                                                 for n in names))
    for k in ("latency_uncached", "latency_cached"):
        lines.append(f"{k}: mean {report[k]['mean_ms']:.2f} ms, p95 {report[k]['p95_ms']:.2f} ms")
    return "\n".join(lines)
