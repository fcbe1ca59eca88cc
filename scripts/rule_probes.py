"""Rule probes for the learner issue: OnChange restricted to some options, as user policies
(`cd scripts && when2ask-manip evaluate --policy rule_probes:onchange_in_pick`). Each asks
where Hard-coded does (no option yet, the running option's termination test passed) and, only
while one of its options runs, whenever the translator's facts differ from those at its last
ask: what a simple rule over the asking policy's own inputs (the option and the facts) gains."""

from __future__ import annotations

import numpy as np

from when2ask_manip.mediator.baselines import ASK, NOT_ASK, AskingPolicy


class OnChangeIn(AskingPolicy):
    """OnChange inside `options` (option values, e.g. "Pick(apple)"), Hard-coded elsewhere."""

    def __init__(self, options: tuple[str, ...]) -> None:
        self.options = frozenset(options)
        self.name = "onchange_in:" + "+".join(sorted(self.options))
        self._asked_at: dict[int, frozenset[str]] = {}

    def reset(self, seed: int | None = None, slot: int = 0) -> None:
        self._asked_at.pop(slot, None)

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        facts = frozenset(info["facts"])
        option = info.get("option")
        changed = self._asked_at.get(slot) != facts
        if option is None or info.get("option_done") or (option in self.options and changed):
            self._asked_at[slot] = facts
            return ASK
        return NOT_ASK


def onchange_in_pick() -> OnChangeIn:
    """Leaves Pick as soon as the facts change (e.g. the apple is held before the arm is back
    at rest, which Pick's own termination test waits for)."""
    return OnChangeIn(("Pick(apple)",))
