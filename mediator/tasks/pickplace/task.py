"""Pick&Place as a MediatorTask: its options, observation, core (MediatorCore), engine lanes and
test episodes (the kitchen's specs)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from gymnasium import spaces

from when2ask_manip.engine import Reset, episode_schedule
from when2ask_manip.mediator.lane_slot import LaneTask
from when2ask_manip.mediator.task import MediatorTask
from when2ask_manip.mediator.tasks.pickplace.core import OPTIONS, MediatorCore
from when2ask_manip.options import Option
from when2ask_manip.planner.vocabulary import FACTS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.catalog import scripted_skill
from when2ask_manip.skills.executor import OnStep

if TYPE_CHECKING:  # (env.py imports this module)
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig

STAGES = ("stage1", "stage2", "stage3")  # picked, at the sink holding it, placed in the sink


class PickPlaceTask(MediatorTask):
    """The kitchen Pick&Place task under a MediatorConfig (env.MediatorConfig): the four
    options, depth and sensor frames, the three stages as its measures, and MediatorCore as
    one env's core. Its episodes are specs of the config's split: the evaluation's episode k
    is reset seed seed + k on spec (seed + k) mod the split's size, training's reset seed
    seed + k with the spec drawn from it.

    `skills`: the in-process env's Skill per option (None: the scripted experts of the
    config's skill definitions); `learned`: the options whose actions the engine's main
    process computes (its batched learned skills; their lanes get ExternalSkill);
    `on_step`: called after every PickPlaceEnv step of the in-process env."""

    name = "pickplace"
    options = tuple(OPTIONS)
    fact_vocabulary = FACTS
    measures = STAGES

    def __init__(self, skills: dict[Option, Skill] | None = None,
                 learned: frozenset[Option] = frozenset(), on_step: OnStep | None = None) -> None:
        self.skills, self.learned, self.on_step = skills, learned, on_step

    def observation_space(self, config: MediatorConfig) -> spaces.Dict:
        from when2ask_manip.mediator.tasks.pickplace.env import observation_space

        return observation_space(config)

    def make_core(self, config: MediatorConfig) -> MediatorCore:
        skills = self.skills or {o: scripted_skill(o, config.skill_definitions)
                                 for o in OPTIONS}
        return MediatorCore(config, skills, on_step=self.on_step)

    def lanes(self, config: MediatorConfig) -> LaneTask:
        from when2ask_manip.mediator.tasks.pickplace.slot import pickplace_lanes

        return pickplace_lanes(config, self.learned)

    def test_schedule(self, episodes: int, seed: int, config: MediatorConfig) -> list[Reset]:
        return episode_schedule(episodes, seed, config.split)

    def split(self, config: MediatorConfig) -> str:
        return config.split

    def report_fields(self, config: MediatorConfig) -> dict:
        """Nothing: a Pick&Place report is told by its "split" (the records before the task
        interface have no "task" key, and `table` reads both)."""
        return {}
