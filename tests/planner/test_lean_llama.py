"""The lean Llama forward: the same logits and scores as transformers' forward."""

import pytest
import torch

from when2ask_manip.options import Option
from when2ask_manip.planner import vocabulary as V
from when2ask_manip.planner.lean_llama import LeanLlama, supports
from when2ask_manip.planner.local_model import LocalModel
from when2ask_manip.planner.prompts import PromptTemplate


@pytest.fixture(scope="module")
def plain() -> LocalModel:
    return LocalModel(dtype="bfloat16", lean=False)


def test_supports_only_plain_llama_models(plain):
    assert supports(plain.model)
    assert not supports(torch.nn.Linear(2, 2))
    with pytest.raises(ValueError, match="not a plain Llama model"):
        LeanLlama(torch.nn.Linear(2, 2))


def test_lean_logits_equal_transformers_with_and_without_a_prefix(plain):
    lean = LeanLlama(plain.model)
    ids = plain.tokenizer("Navigate to the table, then pick the apple.",
                          return_tensors="pt").input_ids[0]  # (n,)
    n, cut = len(ids), len(ids) // 2
    with torch.inference_mode():
        want = plain.model(ids[None]).logits[0]  # (n, vocab)
        got, kv = lean.forward(ids, torch.arange(n), None, rows=torch.arange(n))
        assert torch.equal(got, want)
        assert len(kv) == plain.model.config.num_hidden_layers
        # The second half after a cached first half, with an explicit causal mask.
        _, past = lean.forward(ids[:cut], torch.arange(cut), None)
        mask = torch.zeros(n - cut, n, dtype=got.dtype)
        mask[:, cut:].masked_fill_(torch.ones(n - cut, n - cut).triu(1).bool(),
                                   torch.finfo(got.dtype).min)
        tail, _ = lean.forward(ids[cut:], torch.arange(cut, n), mask, past,
                               rows=torch.arange(n - cut))
        # Against transformers' own cached forward: bf16 attention over a cached prefix rounds
        # differently from the full-sequence forward on some CPUs (0.53 apart on an AMD EPYC,
        # equal on the CI machine), in transformers as in the lean path.
        first = plain.model(ids[None, :cut], use_cache=True)
        hf_tail = plain.model(ids[None, cut:], past_key_values=first.past_key_values).logits[0]
        assert torch.equal(tail, hf_tail)
        assert torch.equal(tail.argmax(-1), want[cut:].argmax(-1))


def test_a_prefix_forward_needs_a_mask(plain):
    lean = LeanLlama(plain.model)
    ids = torch.tensor([1, 2, 3])
    with torch.inference_mode():
        _, past = lean.forward(ids, torch.arange(3), None)
        with pytest.raises(ValueError, match="explicit mask"):
            lean.forward(ids, torch.arange(3, 6), None, past)


def test_planner_scores_are_identical_with_the_lean_forward(plain):
    lean = LocalModel(dtype="bfloat16")
    assert lean.lean is not None and plain.lean is None
    names = [o.value for o in Option]
    for facts in ([V.APPLE_VISIBLE, V.NOT_HOLDING], [V.HOLDING, V.NEAR_SINK], [V.HOLDING]):
        messages = PromptTemplate.load().messages(facts)
        # "sequence" reads the whole vocabulary projection in both; "branch" multiplies by a
        # few rows of it in the lean path, so bf16 rounding may differ in the last bits.
        assert lean.score(messages, names, "sequence") == plain.score(messages, names,
                                                                      "sequence")
        assert lean.score(messages, names)[0] == pytest.approx(
            plain.score(messages, names)[0], abs=0.05)
