"""Prepacked bf16 linears: same outputs as nn.Linear, and the CPU planner uses them."""

import pytest
import torch

from when2ask_manip.options import Option
from when2ask_manip.planner import vocabulary as V
from when2ask_manip.planner.packed_linear import PackedLinear, can_pack, pack_linears

needs_bf16 = pytest.mark.skipif(not can_pack(torch.nn.Linear(2, 2).bfloat16()),
                                reason="no oneDNN bf16 on this CPU")


@needs_bf16
@pytest.mark.parametrize("bias", [False, True])
def test_packed_linear_matches_linear(bias):
    torch.manual_seed(0)
    lin = torch.nn.Linear(64, 96, bias=bias).bfloat16()
    x = torch.randn(2, 7, 64).bfloat16()  # (batch, tokens, in)
    with torch.no_grad():
        assert torch.equal(PackedLinear(lin)(x), lin(x))


def test_pack_linears_replaces_every_linear_and_nothing_else():
    model = torch.nn.Sequential(torch.nn.Linear(4, 4), torch.nn.ReLU(),
                                torch.nn.Sequential(torch.nn.Linear(4, 2)))
    if not can_pack(model.bfloat16()):
        pytest.skip("no oneDNN bf16 on this CPU")
    assert pack_linears(model) == 2
    assert isinstance(model[1], torch.nn.ReLU)
    assert not any(isinstance(m, torch.nn.Linear) for m in model.modules())


def test_float32_models_are_not_packed():
    assert not can_pack(torch.nn.Linear(2, 2))  # fine-tuning loads fp32 and needs gradients


@needs_bf16
def test_packed_planner_scores_equal_unpacked():
    from when2ask_manip.planner.local_model import LocalModel
    from when2ask_manip.planner.prompts import PromptTemplate

    packed = LocalModel(dtype="bfloat16")
    plain = LocalModel(dtype="bfloat16", pack=False)
    assert packed.packed_linears > 0 and plain.packed_linears == 0
    names = [o.value for o in Option]
    for facts in ([V.APPLE_VISIBLE, V.NOT_HOLDING], [V.HOLDING, V.NEAR_SINK]):
        messages = PromptTemplate.load().messages(facts)
        a, b = packed.score(messages, names)[0], plain.score(messages, names)[0]
        # Bit-identical where the CPU has native bf16 (AMX / AVX512-BF16); without it oneDNN's
        # prepacked kernels round differently (seen here: up to 0.11 apart in log-probability), so
        # the claim is the same choice with scores within bf16 rounding.
        assert max(range(len(a)), key=a.__getitem__) == max(range(len(b)), key=b.__getitem__)
        assert max(abs(x - y) for x, y in zip(a, b, strict=True)) < 0.25, (a, b)
