"""The fine-tuning schedule and its configuration checks (no model is loaded)."""

import pytest

from when2ask_manip.planner.finetune import FinetuneConfig, lr_factor


def test_constant_schedule_keeps_the_rate():
    config = FinetuneConfig(steps=50, lr_schedule="constant")
    assert {lr_factor(k, config) for k in range(50)} == {1.0}


def test_cosine_schedule_warms_up_peaks_and_decays_to_zero():
    config = FinetuneConfig(steps=100, lr_schedule="cosine", warmup_steps=10)
    factors = [lr_factor(k, config) for k in range(100)]
    assert factors[0] == pytest.approx(0.1)
    assert factors[9] == pytest.approx(1.0)
    assert factors[10] == pytest.approx(1.0)
    assert all(a >= b for a, b in zip(factors[10:-1], factors[11:], strict=True))  # decays
    assert factors[-1] < 0.01


@pytest.mark.parametrize("kwargs, message", [
    ({"lr_schedule": "linear"}, "lr_schedule='linear'"),
    ({"steps": 10, "warmup_steps": 10}, "warmup_steps=10"),
    ({"steps": 0}, "steps=0"),
])
def test_bad_schedule_is_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FinetuneConfig(**kwargs)
