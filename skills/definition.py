"""The skill interface: one class a skill holds all that defines it (habitat-lab's hrl skills)."""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING

import numpy as np

from when2ask_manip.options import Option
from when2ask_manip.skills.termination import TIME_LIMITS
from when2ask_manip.task import PrivilegedState

if TYPE_CHECKING:  # (skill_env imports the skills)
    from when2ask_manip.skills.base import Skill
    from when2ask_manip.skills.skill_env import SkillEnv


class SkillDefinition(abc.ABC):
    """What one skill is, in one place: the options it runs, its termination test and
    success, its time limit, its training episodes' start and dense reward (SkillEnv), its
    scripted expert and DAgger teacher. skills/navigate.py, pick.py and place.py are the
    three; skills/catalog.py finds the one of an option."""

    name: str  # the skill's name (SKILLS)
    options: tuple[Option, ...]  # the options it runs

    def time_limit(self, option: Option) -> int:
        """Control steps after which the option times out."""
        return TIME_LIMITS[option]

    @abc.abstractmethod
    def is_done(self, option: Option, state: PrivilegedState, stop: bool) -> bool:
        """The option's termination test (what Hard-coded asks on); `stop`: the stop output."""

    @abc.abstractmethod
    def succeeded(self, option: Option, state: PrivilegedState, sensors: np.ndarray,
                  stop: bool, definitions: str) -> bool:
        """Whether the option reached its sub-goal, when it terminated or the episode ended."""

    @abc.abstractmethod
    def scripted(self, option: Option, definitions: str) -> Skill:
        """The privileged-state expert that runs the option (the scripted actor)."""

    # ------------------------------------------------------------- its training env (SkillEnv)
    @abc.abstractmethod
    def start(self, env: SkillEnv) -> tuple[Option, dict[str, np.ndarray], bool]:
        """A training episode's start, drawn with env.np_random after the scene's reset:
        (the option, the observation there, whether the apple is to be put in the grip)."""

    @abc.abstractmethod
    def potential(self, env: SkillEnv, state: PrivilegedState) -> float:
        """Negative distance to the sub-goal (the dense reward is its increase)."""

    @abc.abstractmethod
    def judge(self, env: SkillEnv, state: PrivilegedState, obs: dict, info: dict,
              failure: bool) -> tuple[float, bool, bool]:
        """After a step: (event bonus, success, failure); `failure`: the env's own (the apple
        on the floor, the scene's time-out)."""

    @abc.abstractmethod
    def teacher(self, env: SkillEnv) -> Skill:
        """The DAgger teacher that shadows the episode from its start."""

    def replan(self, env: SkillEnv, teacher: Skill) -> None:  # noqa: B027
        """Every 10 steps: the teacher plans again from where the learner went."""

    def relabel(self, env: SkillEnv, label: np.ndarray) -> np.ndarray:
        """The teacher's (12,) label, changed where the skill's labels say otherwise."""
        return label


class ArmSkill(SkillDefinition):
    """Pick and Place: the arm's work from a standing point in front of its object. Under
    habitat-lab's definitions the skill drives the base there too (experts.MobileExpert) and
    its training episodes start up to 2 m from the object; under the benchmark's, near the
    standing point, the base still."""

    option: Option  # the one option it runs
    holding_at_start: bool  # whether its training episodes start with the apple in the grip

    @abc.abstractmethod
    def object_xy(self, spec) -> np.ndarray:
        """Where its object is (xy, m): habitat's spawn is drawn around it."""

    @abc.abstractmethod
    def standing_pose(self, spec) -> np.ndarray:
        """The base pose (x, y, yaw) its arm works from."""

    @abc.abstractmethod
    def arm_expert(self, pick_teacher: str = "phased") -> Skill:
        """The arm's scripted expert (its DAgger teacher with `pick_teacher`)."""

    def scripted(self, option: Option, definitions: str) -> Skill:
        if definitions == "habitat":
            from when2ask_manip.skills.experts import MobileExpert  # (it composes the skills')

            return MobileExpert(option)
        return self.arm_expert()

    def start(self, env: SkillEnv, obs: dict) -> tuple[Option, dict, bool]:
        spec = env.env.episode_spec
        if env.config.definitions == "habitat":
            return self.option, env.spawn_near(self.object_xy(spec)), self.holding_at_start
        return self.option, env.start_near(self.standing_pose(spec)), self.holding_at_start

    def teacher(self, env: SkillEnv) -> Skill:
        c = env.config
        if c.definitions == "habitat":
            from when2ask_manip.skills.experts import MobileExpert

            return MobileExpert(self.option, funnel=c.pick_teacher == "funnel",
                                settle=c.mobile_teacher == "settle")
        return self.arm_expert(c.pick_teacher)

    def replan(self, env: SkillEnv, teacher: Skill) -> None:
        if env.config.definitions == "habitat":
            teacher.replan(env.env)
