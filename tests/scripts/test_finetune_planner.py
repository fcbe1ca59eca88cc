"""The planner's fine-tuning script: the free-form lists it may tune on (not the held-out sets)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from when2ask_manip.planner.free_phrasings import TEMPLATES, free_queries

ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("finetune_planner",
                                                  ROOT / "scripts" / "finetune_planner.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["finetune_planner"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_free_examples_are_other_lists_than_planner_evals_and_other_sets_sentences():
    script = _script()
    tuned = script.free_examples(("free",), seeds=2)
    assert len(tuned) == 2 * len(free_queries(templates="free"))
    # Drawn afresh: other lists than planner-eval's (short ones, such as the empty list of
    # the situation with no fact, come out the same in any draw).
    evaluated = {tuple(facts) for facts, _ in free_queries(seed=0, templates="free")}
    assert len(evaluated & {tuple(facts) for facts, _ in tuned}) < len(evaluated) / 4
    # The held-out sets share no sentence with what it tunes on.
    sentences = {s for facts, _ in tuned for s in facts}
    for name in set(TEMPLATES) - {"free"}:
        held_out = {s for facts, _ in free_queries(templates=name) for s in facts}
        assert not sentences & held_out, name
    assert script.free_examples((), seeds=4) == []
