"""The high-level options (skills) the planner chooses among and the actor executes."""

from __future__ import annotations

import enum


class Option(enum.Enum):
    """A high-level option; its value is the name the planner reads and writes."""

    NAVIGATE_TABLE = "Navigate(table)"
    PICK = "Pick(apple)"
    NAVIGATE_SINK = "Navigate(sink)"
    PLACE = "Place(apple, sink)"

    @classmethod
    def from_name(cls, name: str) -> Option:
        for option in cls:
            if option.value == name or option.name == name:
                return option
        raise ValueError(f"unknown option {name!r}; allowed: {[o.value for o in cls]}")


# The fixed order in which the task is solved (the Hard-coded plan).
TASK_ORDER = (Option.NAVIGATE_TABLE, Option.PICK, Option.NAVIGATE_SINK, Option.PLACE)
