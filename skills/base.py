"""The Skill interface shared by scripted experts and learned policies."""

from __future__ import annotations

import abc
import copy

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.termination import TIME_LIMITS
from when2ask_manip.task import PrivilegedState


class Skill(abc.ABC):
    """Runs one option: reset at its start, then one 12-d action per step until done."""

    def __init__(self, option: Option) -> None:
        self.option = option
        self.time_limit = TIME_LIMITS[option]

    @abc.abstractmethod
    def reset(self, env: PickPlaceEnv) -> None:
        """Called when the option starts (recurrent state is cleared here)."""

    @abc.abstractmethod
    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv) -> np.ndarray:
        """The next (12,) action. Learned skills read only `obs`; experts read the env's
        privileged state."""

    def is_done(self, state: PrivilegedState, stop: bool) -> bool:
        """The option's termination test (one implementation for every kind of skill: its
        SkillDefinition's)."""
        from when2ask_manip.skills.catalog import is_option_done  # (the skills import this)

        return is_option_done(self.option, state, stop)

    def get_state(self) -> dict:
        """What the option's next actions depend on (plain values, picklable); an expert's
        attributes by default. set_state puts it back (the oracle's lookahead)."""
        return copy.deepcopy(self.__dict__)

    def set_state(self, state: dict) -> None:
        self.__dict__.update(copy.deepcopy(state))
