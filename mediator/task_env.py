"""The mediator MDP over any MediatorTask (TaskMediatorEnv, TaskVecEnv on the rollout engine) and
SkillTask, a task of TaskSkills over one gym env, with its core (TaskCore) and lanes."""

from __future__ import annotations

import abc
from collections import deque
from collections.abc import Callable, Iterator
from functools import partial
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from when2ask_manip.engine import EngineConfig, check_episodes
from when2ask_manip.mediator.lane_slot import LaneSlot, LaneTask, Reset
from when2ask_manip.mediator.mdp import AskingMDP, PlanFn
from when2ask_manip.mediator.protocol import (
    AskingCore,
    TaskMediatorConfig,
    option_one_hot,
    starts_option,
)
from when2ask_manip.mediator.rollout_engine import RolloutEngine
from when2ask_manip.mediator.task import MediatorTask
from when2ask_manip.worker_pool import SlotFactory

# A planner maps (facts, current option, the options it may answer) to a result with .option
# (and .to_dict() for the record): planner.choice_planner.ChoicePlanner, or a rule.
TaskPlanFn = Callable[[list[str], str | None, list[str]], Any]


class TaskSkill(Protocol):
    """One option's policy as the mediator drives it (any object with these members: a
    task's skills need not import the mediator)."""

    time_limit: int  # steps after which the option's time-out ends the episode

    def start(self, env: gym.Env) -> None:
        """Called when the option begins."""

    def act(self, env: gym.Env) -> Any:
        """The env action of this step."""

    def done(self, env: gym.Env) -> bool:
        """The option's termination test, after a step (what Hard-coded asks on)."""


class SkillTask(MediatorTask):
    """A MediatorTask whose options are TaskSkills over one gym env (the MiniGrid rooms): it
    gives the env, the asking policy's frame, the translator and one skill per option, and
    TaskCore is its core; its episodes are drawn from reset seeds."""

    frame_shape: tuple[int, ...]  # (C, H, W) of one frame the asking policy sees
    test_seeds: tuple[int, ...]  # reset seeds of the held-out test episodes
    train_seeds: range  # reset seeds training episodes are drawn from

    @abc.abstractmethod
    def make_env(self) -> gym.Env:
        """A fresh env of the task."""

    @abc.abstractmethod
    def frame(self, env: gym.Env, obs: Any) -> np.ndarray:
        """(C, H, W) float32 in [0, 1]: the asking policy's view of one env observation."""

    @abc.abstractmethod
    def facts(self, env: gym.Env) -> list[str]:
        """The translator: the planner's description of the current state."""

    def candidates(self, facts: list[str]) -> list[str]:
        """The options the planner may answer for these facts (all, unless the task says)."""
        return list(self.options)

    @abc.abstractmethod
    def make_skill(self, option: str) -> TaskSkill:
        """The actor's policy for an option."""

    def success(self, info: dict) -> bool:
        return bool(info.get("success"))

    def observation_space(self, config: TaskMediatorConfig) -> spaces.Dict:
        return task_observation_space(self, config)

    def make_core(self, config: TaskMediatorConfig) -> TaskCore:
        return TaskCore(self, config)

    def lanes(self, config: TaskMediatorConfig) -> LaneTask:
        return task_lanes(self, config)

    def test_schedule(self, episodes: int, seed: int,
                      config: TaskMediatorConfig) -> list[Reset]:
        """Episode k: the test seed k mod their number (whatever `seed`, which seeds the
        policy)."""
        check_episodes(episodes)
        return [(self.test_seeds[k % len(self.test_seeds)], None) for k in range(episodes)]

    def plan_fn(self, planner: TaskPlanFn) -> PlanFn:
        """The planner asked to choose among the options the facts allow."""
        return partial(plan_among_candidates, self, planner)

    def episode_seed(self, seed: int | None, rng: np.random.Generator) -> int:
        """`seed`, or one of the training seeds drawn with `rng`."""
        if seed is None:
            seed = int(self.train_seeds[int(rng.integers(len(self.train_seeds)))])
        return seed


def task_observation_space(task: SkillTask, config: TaskMediatorConfig) -> spaces.Dict:
    """The asking policy's observation over a task: its frames, option, status, forced flag."""
    c = config
    channels, height, width = task.frame_shape
    keys = {"frames": spaces.Box(0.0, 1.0, (c.frames * channels, height, width), np.float32),
            "option": spaces.Box(0.0, 1.0, (len(task.options) + 1,), np.float32)}
    if c.option_status:
        keys["status"] = spaces.Box(0.0, 1.0, (2,), np.float32)
    if c.fact_input:  # (the facts now, the facts at the last ask), multi-hot
        if not task.fact_vocabulary:
            raise ValueError(f"fact_input=True is not allowed for task {task.name!r}: it has "
                             "no fact vocabulary (MediatorTask.fact_vocabulary)")
        keys["facts"] = spaces.Box(0.0, 1.0, (2 * len(task.fact_vocabulary),), np.float32)
    if c.mark_forced:  # 1 where the next decision is forced (forced_decision)
        keys["forced"] = spaces.Box(0.0, 1.0, (1,), np.float32)
    return spaces.Dict(keys)


class TaskCore(AskingCore):
    """One env's side of the mediator MDP over a SkillTask (mdp.MediatorCoreProtocol): the
    task env, the running option's skill and time limit, the frame stack, eq. 1 and the info."""

    # an ended option named again goes on (protocol.starts_option; the engine reads it too)
    restart_ended = False

    def __init__(self, task: SkillTask, config: TaskMediatorConfig) -> None:
        self.task, self.config = task, config
        self.fact_vocabulary = task.fact_vocabulary  # what fact_input's multi-hots are over
        self.env = task.make_env()
        self.option: str | None = None
        self.skill: TaskSkill | None = None
        self.interactions = self.steps = self.option_steps = 0
        self.seed: int | None = None

    def observation_space(self) -> spaces.Dict:
        return task_observation_space(self.task, self.config)

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.seed = seed
        self.option, self.skill = None, None
        self.reset_asks()
        self.steps = self.option_steps = 0
        self._done_test = False
        self.trace: list[dict] = []
        first = self.task.frame(self.env, obs)
        self._frames = deque([first] * self.config.frames, maxlen=self.config.frames)
        self._see_facts()
        return self.observation(), self._info(info, asked=False, plan=None)

    def facts(self) -> list[str]:
        """The task's translator on the current state (what the planner reads)."""
        return self.task.facts(self.env)

    def decide(self, asked: bool, planned: str | None, plan: dict | None = None) -> None:
        """The first half of a step: an ask's count, eq. 1 and the answer's option."""
        self._asked, self._plan, self._reward = asked, None, 0.0
        if asked:  # its count and eq. 1's penalty (self._facts: this state's)
            self._reward -= self.count_ask(planned, lambda: self._facts)
            self._plan = plan if plan is not None else {"option": planned}
            # (an ended option named again goes on here: restarting MiniGrid's options at
            # their end cut Hard-coded from 45 to 36 % in ColoredDoorKey, docs/headroom.md)
            if starts_option(planned, self.option, self._done_test,
                             restart_ended=self.restart_ended):
                self._switch(planned)
        return None

    def act(self) -> tuple:
        """The second half: one env step of the running option's skill."""
        obs, env_reward, terminated, truncated, info = self.env.step(self.skill.act(self.env))
        reward = self._reward + float(env_reward)
        self.steps += 1
        self.option_steps += 1
        self.trace[-1]["steps"] += 1
        self._done_test = bool(self.skill.done(self.env))
        if self.option_steps >= self.skill.time_limit and not (terminated or truncated):
            truncated = True
            info = {**info, "option_timeout": self.option}
        self._see_facts()
        self._frames.append(self.task.frame(self.env, obs))
        return (self.observation(), reward, terminated, truncated,
                self._info(info, self._asked, self._plan))

    def record(self, info: dict, terminated: bool) -> dict:
        """What the episode that just ended achieved (evaluation's per-episode record)."""
        success = self.task.success(info)
        end = "success" if success else ("terminated" if terminated else
                                         f"timeout {info.get('option_timeout', 'episode')}")
        return {"seed": self.seed, "success": success, "interactions": self.interactions,
                "steps": self.steps, "end": end, "options": [dict(t) for t in self.trace],
                "asks": dict(self.ask_kinds)}

    def close(self) -> None:
        self.env.close()

    def _switch(self, option: str) -> None:
        if option not in self.task.options:
            raise ValueError(f"the planner answered {option!r}; the task's options are "
                             f"{list(self.task.options)}")
        self.option, self.option_steps = option, 0
        self.skill = self.task.make_skill(option)
        self.skill.start(self.env)
        self.trace.append({"option": option, "steps": 0})

    def observation(self) -> dict[str, np.ndarray]:
        obs = {"frames": np.concatenate(list(self._frames)).astype(np.float32),
               "option": option_one_hot(self.task.options, self.option)}
        limit = self.skill.time_limit if self.skill else 1
        return self.protocol_obs(obs, self._done_test, self.option_steps, limit,
                                 lambda: self._facts)

    def _see_facts(self) -> None:
        """After a reset or step: whether the translator's facts differ from the last step's."""
        self._facts = self.task.facts(self.env)  # _info reports these: one translation a step
        self._watch.see(self._facts)

    def decision_info(self) -> dict:
        """What the next step's ask rule reads (asks())."""
        return {"option": self.option, "option_done": self._done_test,
                "option_steps": self.option_steps, "facts_changed": self._watch.changed,
                "facts_pending": self._watch.pending}

    def _info(self, info: dict, asked: bool, plan: dict | None) -> dict:
        return {"success": self.task.success(info), "interactions": self.interactions,
                "asked": asked, "option": self.option, "option_done": self._done_test,
                "option_steps": self.option_steps, "plan": plan,
                "facts": self._facts, "facts_changed": self._watch.changed,
                "facts_pending": self._watch.pending,
                **({"option_timeout": info["option_timeout"]} if "option_timeout" in info
                   else {})}


class TaskMediatorEnv(AskingMDP):
    """The mediator MDP over any MediatorTask, one env in this process (mdp.AskingMDP over
    the task's core). Over a SkillTask: observation "frames" (frames * C, H, W), the last
    `frames` task frames stacked oldest first; "option", the current option one-hot (none +
    the task's options); with option_status, "status" (2). Action: 0 = keep the option, 1 =
    ask the planner (forced while no option runs). Reward: the task env's reward - penalty *
    [ask and the answer is the current option] (paper eq. 1). Episodes end as the task env's
    do, or when an option passes its time limit.

    reset(seed=None) lets the task draw the episode's reset seed (a SkillTask: from its
    training seeds, with the env's own generator), so SB3 can auto-reset it; evaluation
    passes test seeds."""

    def __init__(self, task: MediatorTask, planner: Callable | None,
                 config: TaskMediatorConfig | None = None) -> None:
        self.task, self.planner = task, planner
        config = config or TaskMediatorConfig()
        super().__init__(task.make_core(config), task.plan_fn(planner), config, task.options,
                         task.observation_space(config))

    @property
    def seed_used(self) -> int | None:
        return self.core.seed

    def episode_seed(self, seed: int | None) -> int | None:
        return self.task.episode_seed(seed, self.np_random)


class TaskSlot(LaneSlot):
    """One env of a MediatorTask in the rollout engine's worker: its TaskCore."""

    def __init__(self, task: SkillTask, config: TaskMediatorConfig) -> None:
        super().__init__(TaskCore(task, config))


def plan_among_candidates(task: SkillTask, planner: TaskPlanFn, facts: list[str],
                          option: str | None):
    """The task's planner asked to choose among the options these facts allow."""
    return planner(facts, option, task.candidates(facts))


def task_lanes(task: SkillTask, config: TaskMediatorConfig) -> LaneTask:
    """A SkillTask as the rollout engine runs it: TaskSlot lanes, the planner choosing
    among the facts' candidates, an ended option named again going on (TaskCore.decide),
    training episodes on the task's training seeds."""
    return LaneTask(tuple(task.options), task_observation_space(task, config),
                    SlotFactory(TaskSlot, (task, config)), partial(plan_among_candidates, task),
                    restart_ended=TaskCore.restart_ended, train_seeds=task.train_seeds)


class TaskVecEnv(RolloutEngine):
    """N TaskMediatorEnvs of `task` on the rollout engine (rollout_engine.RolloutEngine):
    the same observation, action, reward and info; the planner here, a SkillTask's skills in
    its workers (or here, with engine.workers 0: its envs are cheap), an `actor`'s batched
    skills here (Pick&Place's learned ones). Default schedule: the task's training episodes
    from `seed` (LaneTask.episodes)."""

    def __init__(self, task: MediatorTask, planner: Callable | None,
                 config: TaskMediatorConfig | None = None, engine: EngineConfig | None = None,
                 seed: int = 0, episodes: Iterator[Reset] | None = None,
                 plan_many: Callable | None = None, actor: Any = None) -> None:
        config = config or TaskMediatorConfig()
        self.task = task
        super().__init__(planner, config, task.lanes(config), engine, seed, episodes,
                         plan_many, actor)
