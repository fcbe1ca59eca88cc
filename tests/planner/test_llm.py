"""The bundled LLM for real: offline load, constrained choice, serve-llm over HTTP, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from when2ask_manip.options import Option
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.planner import vocabulary as V

CLEAR = [
    ([V.NOT_HOLDING], Option.NAVIGATE_TABLE),
    ([V.APPLE_VISIBLE, V.APPLE_IN_REACH, V.NOT_HOLDING, V.NEAR_TABLE], Option.PICK),
    ([V.HOLDING, V.NEAR_TABLE], Option.NAVIGATE_SINK),
    ([V.APPLE_VISIBLE, V.HOLDING, V.NEAR_SINK], Option.PLACE),
]


@pytest.fixture(scope="module")
def local_planner():
    return Planner(PlannerConfig())


def test_bundled_model_plans_clear_observations(local_planner):
    assert "+" in local_planner.model_name, "the shipped adapter should be loaded"
    for facts, answer in CLEAR:
        result = local_planner.plan(facts)
        assert result.option is answer, (facts, result)
        assert not result.cache_hit and result.prompt_tokens > 0


def test_repeated_observation_is_a_cache_hit_and_still_an_interaction(local_planner):
    before = (local_planner.interactions, local_planner.cache_hits)
    first = local_planner.plan([V.HOLDING])
    second = local_planner.plan([V.HOLDING])
    assert second.cache_hit and second.option is first.option and second.prompt_tokens == 0
    assert local_planner.interactions == before[0] + 2
    assert local_planner.cache_hits >= before[1] + 1


def test_http_backend_against_serve_llm_matches_local(served, local_planner):
    remote = Planner(PlannerConfig(backend="http", base_url=served))
    for facts, _ in CLEAR + [([V.APPLE_VISIBLE, V.NOT_HOLDING, V.NEAR_SINK], None)]:
        assert remote.plan(facts).option is local_planner.plan(facts).option
    # The log-probability path scores a plain-text prompt: it must agree with the server's own
    # likelihood of the same text (a direct forward pass below) and return valid options.
    scored = Planner(PlannerConfig(backend="http", base_url=served, http_scoring="logprobs"))
    result = scored.plan(CLEAR[2][0])
    assert result.option in Option and not result.fallback and result.prompt_tokens > 0
    prompt = "Observation: ['robot is holding the apple']\nNext skill:"
    names = [" " + o.value for o in Option]
    remote, _ = scored._http.score(prompt, names)  # noqa: SLF001 (plumbing check)
    lm = local_planner._local  # noqa: SLF001
    for name, value in zip(names, remote, strict=True):
        tokens, logps, offsets = lm.prompt_logprobs(prompt + name)
        local = sum(v for o, v in zip(offsets, logps, strict=True)
                    if o >= len(prompt) and v is not None)
        assert any(o == len(prompt) for o in offsets)  # a token starts where the option does
        assert value == pytest.approx(local, abs=1e-4)
    # llama.cpp's grammar field: serve-llm reads a choice grammar as the same constrained choice.
    by_grammar = Planner(PlannerConfig(backend="http", base_url=served, http_scoring="grammar"))
    for facts, _ in CLEAR:
        assert by_grammar.plan(facts).option is local_planner.plan(facts).option
    assert by_grammar.unconstrained_replies == 0 and by_grammar.mode == "score/grammar"
    free = Planner(PlannerConfig(backend="http", base_url=served, choice="generate"))
    result = free.plan(CLEAR[0][0])
    assert result.completion_tokens > 0 and result.raw


def test_plan_many_over_http_answers_each_ask(served, local_planner):
    """The engine's asks of one step: distinct ones go to the server concurrently, repeats
    come from the cache, and every ask counts as an interaction."""
    remote = Planner(PlannerConfig(backend="http", base_url=served))
    queries = [(facts, None) for facts, _ in CLEAR] + [(CLEAR[0][0], None)]
    results = remote.plan_many(queries)
    assert [r.option for r in results] == [local_planner.plan(f).option for f, _ in queries]
    assert remote.interactions == len(queries) and remote.cache_hits == 1
    assert results[-1].cache_hit and not results[0].cache_hit


def test_plan_cli_json_last_line():
    out = subprocess.run([sys.executable, "-m", "when2ask_manip.cli", "plan", "--facts",
                          json.dumps([V.HOLDING, V.NEAR_SINK]), "--json"],
                         capture_output=True, text=True, check=True).stdout
    record = json.loads(out.strip().splitlines()[-1])
    assert record["option"] == "Place(apple, sink)"
    assert {"raw", "latency_s", "cache_hit", "fallback"} <= set(record)


def test_plan_cli_rejects_unknown_facts():
    proc = subprocess.run([sys.executable, "-m", "when2ask_manip.cli", "plan", "--facts",
                           '["robot is dancing"]'], capture_output=True, text=True)
    assert proc.returncode == 2 and "robot is dancing" in proc.stderr


def test_cached_batched_scores_equal_a_plain_forward():
    import torch

    from when2ask_manip.planner.local_model import LocalModel
    from when2ask_manip.planner.prompts import PromptTemplate

    lm = LocalModel(dtype="float32")  # exact arithmetic: bf16 rounding differs by path
    messages = PromptTemplate.load().messages([V.APPLE_VISIBLE, V.NOT_HOLDING])
    names = [o.value for o in Option]
    scores, _ = lm.score(messages, names, "sequence")
    prefix, query = lm.split_prompt(messages)
    for name, score in zip(names, scores, strict=True):
        parts = [lm._ids(t)[0] for t in (prefix, query, name + lm.answer_suffix())]  # noqa: SLF001
        ids = torch.cat(parts)[None]
        with torch.no_grad():
            logp = torch.log_softmax(lm.model(ids).logits[0].float(), -1)
        n = len(parts[2])
        start = ids.shape[1] - n
        plain = sum(float(logp[start - 1 + j, ids[0, start + j]]) for j in range(n))
        assert score == pytest.approx(plain, abs=1e-3)


def test_branch_scores_equal_constrained_decoding_on_a_plain_forward():
    import torch

    from when2ask_manip.planner.local_model import LocalModel
    from when2ask_manip.planner.prompts import PromptTemplate

    lm = LocalModel(dtype="float32")
    messages = PromptTemplate.load().messages([V.HOLDING, V.NEAR_SINK])
    names = [o.value for o in Option]
    scores, _ = lm.score(messages, names)
    prefix, query = lm.split_prompt(messages)
    answers = [lm._ids(n + lm.answer_suffix())[0].tolist() for n in names]  # noqa: SLF001
    for answer, score in zip(answers, scores, strict=True):
        ids = torch.cat([lm._ids(prefix)[0], lm._ids(query)[0], torch.tensor(answer)])  # noqa: SLF001
        with torch.no_grad():
            logits = lm.model(ids[None]).logits[0]
        start, want = len(ids) - len(answer), 0.0
        for j, token in enumerate(answer):  # where the options part ways, softmax over them
            allowed = sorted({a[j] for a in answers if a[:j] == answer[:j] and len(a) > j})
            if len(allowed) > 1:
                logp = torch.log_softmax(logits[start + j - 1, allowed], -1)
                want += float(logp[allowed.index(token)])
        assert score == pytest.approx(want, abs=1e-3)
    assert sum(torch.tensor(scores).exp()) == pytest.approx(1.0, abs=1e-4)
    assert lm.score(messages, names[:1])[0] == [0.0]  # one candidate: nothing to choose


def test_auto_dtype_is_bf16_only_where_the_cpu_has_avx512():
    import torch

    from when2ask_manip.planner.local_model import resolve_dtype

    avx512 = torch.backends.cpu.get_cpu_capability().startswith("AVX512")
    assert resolve_dtype("auto") == ("bfloat16" if avx512 else "float32")
    assert resolve_dtype("bfloat16") == "bfloat16" and resolve_dtype("float32") == "float32"
