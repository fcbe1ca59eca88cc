"""Pick&Place's held-out validation episodes: the last 100 of the 1,000 training specs, which
training does not draw from while validation is on."""

from __future__ import annotations

from when2ask_manip.engine import Reset
from when2ask_manip.specs import SPLIT_SIZES

VAL_SPECS = 100  # the last training specs (900-999) are held out when validation is on
TRAIN_SPEC_POOL = SPLIT_SIZES["train"] - VAL_SPECS  # what training draws from then
VAL_SEED = 50_000  # validation episode k: reset seed VAL_SEED + k (no test or training seed)


def validation_schedule(episodes: int) -> list[Reset]:
    """Episode k: reset seed VAL_SEED + k on held-out training spec TRAIN_SPEC_POOL + k mod
    VAL_SPECS, the same episodes at every validation and in every run."""
    return [(VAL_SEED + k, {"spec_index": TRAIN_SPEC_POOL + k % VAL_SPECS})
            for k in range(episodes)]
