"""The skills by name and by option: each option's one SkillDefinition, and what reads it."""

from __future__ import annotations

import numpy as np

from when2ask_manip.options import Option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.definition import SkillDefinition
from when2ask_manip.skills.navigate import Navigate
from when2ask_manip.skills.pick import Pick
from when2ask_manip.skills.place import Place
from when2ask_manip.task import PrivilegedState

# One class a skill (a new skill: its module beside these and one entry here).
SKILL_CLASSES: dict[str, type[SkillDefinition]] = {"navigate": Navigate, "pick": Pick,
                                                   "place": Place}
_BY_OPTION: dict[Option, SkillDefinition] = {
    option: cls() for cls in SKILL_CLASSES.values() for option in cls.options}


def skill_definition(option: Option) -> SkillDefinition:
    """The skill that runs `option`."""
    try:
        return _BY_OPTION[option]
    except KeyError:
        raise ValueError(f"option={option!r} is not allowed; use one of "
                         f"{[o.value for o in _BY_OPTION]}") from None


def is_option_done(option: Option, state: PrivilegedState, stop: bool) -> bool:
    """The option's termination test: Pick, holding and arm at rest; Place, released, apple at
    rest in the sink, arm at rest; Navigate, the policy's own stop output."""
    return skill_definition(option).is_done(option, state, stop)


def option_succeeded(option: Option, state: PrivilegedState, sensors: np.ndarray,
                     stop: bool, definitions: str = "benchmark") -> bool:
    """Whether an option reached its sub-goal, when it terminated or the episode ended:
    Navigate's success test under `definitions` (its termination is only the stop output), Pick's
    termination test (holding, arm at rest), Place's apple placed (the episode ends there, on
    Stage3, before the arm is back at rest)."""
    return skill_definition(option).succeeded(option, state, sensors, stop, definitions)


def scripted_skill(option: Option, definitions: str = "benchmark") -> Skill:
    """The privileged-state expert for an option under a skill definition ("habitat":
    Navigate stops where NavToObjSuccess first holds, Pick and Place drive the base to their
    standing point first, as habitat-lab's do)."""
    return skill_definition(option).scripted(option, definitions)
