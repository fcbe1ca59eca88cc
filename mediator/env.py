"""The mediator MDP: at every step, ask the LLM planner for an option or keep the current one."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.mediator.asks import AskHistogram, goal_distance
from when2ask_manip.mediator.task_env import (
    ASK,
    NOT_ASK,
    TaskMediatorConfig,
    asks,
    forced_decision,
)
from when2ask_manip.mediator.translator import (
    NOISE_STREAM,
    TRANSLATOR_PHRASINGS,
    noisy_facts,
    paraphrased_facts,
    translate,
)
from when2ask_manip.options import Option
from when2ask_manip.planner.vocabulary import FACTS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.chain import episode_end
from when2ask_manip.skills.executor import OptionExecutor, Segment
from when2ask_manip.skills.experts import scripted_skill
from when2ask_manip.skills.names import SKILL_DEFINITIONS
from when2ask_manip.skills.termination import option_succeeded
from when2ask_manip.specs import SPLIT_SIZES
from when2ask_manip.task import SENSOR_DIM

OPTIONS = list(Option)
MODES = ("ask", "options")
# A planner is anything that maps (facts, current option) to a result with an .option (and,
# for the cost record, .to_dict()): when2ask_manip.planner.Planner, or a stand-in in tests.
PlanFn = Callable[[list[str], Option | None], Any]
# What an answer cost: kept out of info["plan"], which must repeat for the same seed and
# actions (gymnasium's check_env compares it), and available as MediatorEnv.last_plan_cost.
PLAN_COST_FIELDS = ("latency_s", "cache_hit", "prompt_tokens", "completion_tokens", "attempts")


def split_plan_record(result: Any) -> tuple[dict | None, dict | None]:
    """A planner result's (answer record for info["plan"], cost record), or (None, None) for a
    stand-in without .to_dict()."""
    if not hasattr(result, "to_dict"):
        return None, None
    record = result.to_dict()
    cost = {k: record.pop(k) for k in PLAN_COST_FIELDS if k in record}
    return record, cost


@dataclass(frozen=True)
class MediatorConfig(TaskMediatorConfig):
    """The Pick&Place mediator MDP's knobs: the asking protocol's (penalty, frames,
    option_status, ask_on_termination, keep_unless_changed, mark_forced;
    task_env.TaskMediatorConfig) and these."""

    depth_size: int = setting(64, low=1)  # side of the head depth frames the asking policy sees
    render_size: int = 0  # side of the rendered depth the skills read (0: depth_size); the
    # asking policy's frames are block-averaged from it
    split: str = setting("train", choices=tuple(SPLIT_SIZES))  # episode specs
    spec_pool: int = setting(0, low=0)  # unseeded resets draw from the split's first N
    # specs (0: all; PickPlaceConfig.spec_pool)
    max_episode_steps: int = setting(1500, low=1)  # PickPlaceEnv horizon
    mode: str = setting("ask", choices=MODES)  # "ask": {keep, ask the planner}; "options":
    # pick the option, no LLM (Never)
    # whose definitions the skills follow (the scripted experts and Navigate's recorded
    # success): "benchmark" or "habitat" (skills/skill_env.py; set by --skill-rules)
    skill_definitions: str = setting("benchmark", choices=SKILL_DEFINITIONS)
    translator_noise: float = setting(0.0, low=0, high=1)  # p: at each step each fact is,
    # with probability p, dropped or replaced by its negation (mediator/translator.py:
    # noisy_facts; seeded by the episode), for the planner, OnChange and the info alike
    # how the translator words the facts: "vocabulary" (its own phrasings) or a free-form set
    # of free_phrasings.TEMPLATES (mediator/translator.py: paraphrased_facts; after the noise)
    translator_phrasing: str = setting("vocabulary", choices=TRANSLATOR_PHRASINGS)
    fact_input: bool = False  # add obs["facts"]: the translator's facts now and at the last
    # ask, each a multi-hot over the vocabulary (FACTS), so the policy sees what changed

    def __post_init__(self) -> None:
        check_fields(self)
        if self.spec_pool > SPLIT_SIZES[self.split]:
            raise ValueError(f"spec_pool={self.spec_pool!r} is not allowed for split "
                             f"{self.split!r}; use 0 (all) or at most "
                             f"{SPLIT_SIZES[self.split]}")
        r = self.render_size
        if r < 0 or r % self.depth_size:
            raise ValueError(f"render_size={r!r} is not allowed; use 0 (render at depth_size) "
                             f"or a multiple of depth_size={self.depth_size}")

    @property
    def render(self) -> int:
        """The rendered depth side."""
        return self.render_size or self.depth_size


class MediatorCore:
    """One env's side of the mediator MDP, without the planner and without learned-policy
    forwards, so that it can live in a worker process: the PickPlaceEnv, the option executor
    (Reset Arm, termination tests, time limits), the frame stack, the eq. 1 reward, the info.

    A mediator step is `decide(asked, planned, plan_record)` (the ask's penalty and the
    option switch, Reset Arm included) and then `act(action)` (one step of the option; None
    lets a scripted skill act here). `skills` maps each option to a Skill; ExternalSkill
    marks the options whose actions come from outside (the batched learned actor)."""

    def __init__(self, config: MediatorConfig, skills: dict[Option, Skill],
                 on_step=None) -> None:
        self.config = c = config
        self.env = PickPlaceEnv(split=c.split, depth_size=c.render, spec_pool=c.spec_pool,
                                max_episode_steps=c.max_episode_steps)
        self.executor = OptionExecutor(self.env, skills, on_step, keep_frames=c.frames)
        self._pending: Segment | None = None
        self._episodes = -1  # resets so far, for the noise of unseeded (training) episodes

    @property
    def option(self) -> Option | None:
        return self.executor.option

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict]:
        _, info = self.executor.reset(seed=seed, options=options)
        self.interactions = 0
        self.steps = 0
        self.seed = seed
        self._pending = None
        self._done_now = False  # the running option's termination test passed on the last step
        # The options run, in order, with how each ended: "done" (its termination test had
        # passed when the next started), "switched" (left before), or the episode's end; and
        # "success": whether its sub-goal held when its test last passed (skills/termination).
        self.trace: list[dict] = []
        self._done = False
        self.ask_hist = AskHistogram()  # where this episode asked (mediator/asks.py)
        self._episodes += 1
        # The noise draws from the episode alone: its seed, or (training's unseeded resets)
        # its spec and how many episodes this core has run.
        self._episode_key = (seed,) if seed is not None \
            else (self.env.episode_spec.index, self._episodes, 1)
        self._noise_rng = np.random.default_rng([NOISE_STREAM, *self._episode_key])
        self._noisy: tuple[int, list[str]] | None = None
        self._asked_facts = np.zeros(len(FACTS), np.float32)  # no ask yet: no facts read
        self._last_facts: frozenset[str] | None = None  # the facts the last step showed
        self._facts_changed = True  # the first step's facts are new
        return self.observation(), self._info(info, asked=False, plan=None, done_test=False)

    def get_state(self) -> dict:
        """The whole episode state between two steps (picklable): the executor's (env,
        skills, frames), the counters, the trace and the ask counts. set_state on a core of
        the same config replays the same steps (the oracle's lookahead)."""
        if self._pending is not None:
            raise RuntimeError("get_state() between decide() and act(): finish the step first")
        return {"executor": self.executor.get_state(), "seed": self.seed,
                "interactions": self.interactions, "steps": self.steps,
                "done_now": self._done_now, "done": self._done,
                "trace": copy.deepcopy(self.trace), "ask_hist": copy.deepcopy(self.ask_hist.counts),
                "noise": (copy.deepcopy(self._noise_rng.bit_generator.state), self._noisy),
                "episode_key": self._episode_key, "asked_facts": self._asked_facts.copy(),
                "last_facts": self._last_facts, "facts_changed": self._facts_changed}

    def set_state(self, state: dict) -> tuple[dict[str, np.ndarray], list[str]]:
        """Restores get_state's dict; returns the mediator observation and the facts."""
        self.executor.set_state(state["executor"])
        self.seed, self.interactions = state["seed"], state["interactions"]
        self.steps, self._done_now, self._done = state["steps"], state["done_now"], state["done"]
        self.trace = copy.deepcopy(state["trace"])
        self.ask_hist = AskHistogram()
        self.ask_hist.counts = copy.deepcopy(state["ask_hist"])
        rng_state, self._noisy = state["noise"]
        self._episode_key = state["episode_key"]
        self._asked_facts = state["asked_facts"].copy()
        self._last_facts = state["last_facts"]
        self._facts_changed = state["facts_changed"]
        # A fresh generator: the oracle restores onto cores that have never been reset.
        self._noise_rng = np.random.default_rng()
        self._noise_rng.bit_generator.state = copy.deepcopy(rng_state)
        self._pending = None
        return self.observation(), self.facts()

    def facts(self) -> list[str]:
        """The translator's description of the current state (what the planner reads); with
        translator_noise, one noisy draw per step, whoever asks; with translator_phrasing,
        worded from a free-form set (the same facts read the same within an episode)."""
        facts = self._vocabulary_facts()
        if self.config.translator_phrasing != "vocabulary":
            facts = paraphrased_facts(facts, self.config.translator_phrasing,
                                      self._episode_key)
        return facts

    def _vocabulary_facts(self) -> list[str]:
        """The translator's facts in its own vocabulary, after the noise, before any
        paraphrase (what obs["facts"] encodes)."""
        facts = translate(self.env.privileged_state(), self.config.skill_definitions)
        if self.config.translator_noise:
            if self._noisy is None or self._noisy[0] != self.steps:
                self._noisy = (self.steps, noisy_facts(facts, self.config.translator_noise,
                                                       self._noise_rng))
            facts = list(self._noisy[1])
        return facts

    def _fact_vector(self) -> np.ndarray:
        present = set(self._vocabulary_facts())
        return np.array([f in present for f in FACTS], np.float32)  # (len(FACTS),)

    def actor_obs(self) -> dict[str, np.ndarray]:
        """The latest PickPlaceEnv observation (what a skill policy reads)."""
        return self.executor.obs

    def decide(self, asked: bool, planned: Option | None, plan: dict | None = None
               ) -> tuple | None:
        """The first half of a step: `asked` counts an interaction and `planned` is its answer
        (or, without an ask, the option to run: mode "options"). A new option starts after
        Reset Arm. Returns the finished step if the episode ended in Reset Arm, else None
        (then `act` completes the step)."""
        seg = Segment()
        self._plan = plan
        self._asked = asked
        if self.option is not None:  # the decision was taken while this option ran
            self.ask_hist.add(self.option, self.executor.option_steps,
                              goal_distance(self.option, self.env.privileged_state()), asked)
        if asked:
            self.interactions += 1
            if self.config.fact_input:
                self._asked_facts = self._fact_vector()
            if planned is self.option:  # eq. 1: the answer repeats the running option
                seg.reward -= self.config.penalty
        if starts_option(planned, self.option, self._done_now):
            if self.trace:
                self.trace[-1]["end"] = "done" if self._done else "switched"
            self.trace.append({"option": planned.value, "steps": 0, "end": "",
                               "success": False})
            self._done = False
            switch = self.executor.start(planned)
            seg.reward += switch.reward
            seg.info = switch.info
            if switch.ended is not None:
                return self._finish(seg.reward, seg.info, switch.ended, done_test=False)
        self._pending = seg
        return None

    def act(self, action: np.ndarray | None = None) -> tuple:
        """The second half: one control step of the running option."""
        seg, self._pending = self._pending, None
        if seg is None:
            raise RuntimeError("act() needs decide() first")
        out = self.executor.step(action)
        self.trace[-1]["steps"] += 1
        self._done = self._done or out.done
        if out.done or out.ended is not None:  # did it reach its sub-goal (Navigate:
            # stopped near and facing its target; Place: the apple placed, Stage3)?
            self.trace[-1]["success"] = option_succeeded(
                self.option, self.env.privileged_state(), self.executor.obs["sensors"],
                bool(out.info["stop"]), self.config.skill_definitions)
        return self._finish(seg.reward + out.reward, out.info, out.ended, out.done)

    def record(self, info: dict, terminated: bool) -> dict:
        """What the episode that just ended achieved (evaluation's per-episode record)."""
        end = episode_end(info, terminated)
        if self.trace and not self.trace[-1]["end"]:
            self.trace[-1]["end"] = end
        return {"seed": self.seed, "spec_index": self.env.episode_spec.index,
                "stage1": bool(info.get("stage1")), "stage2": bool(info.get("stage2")),
                "stage3": bool(info.get("stage3")), "interactions": self.interactions,
                "steps": self.steps, "env_steps": self.executor.env_steps,
                "end": end, "options": [dict(t) for t in self.trace],
                "ask_hist": self.ask_hist.counts}

    def observation(self) -> dict[str, np.ndarray]:
        frames = self.executor.frames
        one_hot = np.zeros(len(OPTIONS) + 1, dtype=np.float32)
        one_hot[0 if self.option is None else 1 + OPTIONS.index(self.option)] = 1.0
        depth = np.stack([f["depth"][..., 0] for f in frames])  # (frames, R, R)
        if self.config.render != self.config.depth_size:
            k = self.config.render // self.config.depth_size
            s = self.config.depth_size
            depth = depth.reshape(len(frames), s, k, s, k).mean(axis=(2, 4))
        obs = {"depth": depth,
               "sensors": np.concatenate([f["sensors"] for f in frames]),
               "option": one_hot}
        if self.config.option_status:
            limit = self.executor.skills[self.option].time_limit if self.option else 1
            obs["status"] = np.array([float(self._done_now),
                                      min(1.0, self.executor.option_steps / limit)], np.float32)
        if self.config.fact_input:  # (2 * len(FACTS),): the facts now, then at the last ask
            obs["facts"] = np.concatenate([self._fact_vector(), self._asked_facts])
        if self.config.mark_forced:  # (1,)
            obs["forced"] = np.array([float(forced_decision(self.config, self.decision_info()))],
                                     np.float32)
        return obs

    def close(self) -> None:
        self.env.close()

    def _finish(self, reward: float, info: dict, ended: str | None, done_test: bool) -> tuple:
        self.steps += 1
        self._done_now = done_test
        if not info:
            info = {"stage1": False, "stage2": False, "stage3": False, "stage": 0}
        out = self._info(info, self._asked, self._plan, done_test)
        return (self.observation(), reward, ended == "terminated", ended == "truncated", out)

    def _info(self, info: dict, asked: bool, plan: dict | None, done_test: bool) -> dict:
        keys = ("stage1", "stage2", "stage3", "stage", "sim_error", "option_timeout")
        out = {k: info[k] for k in keys if k in info}
        facts = self.facts()
        changed = self._last_facts is None or frozenset(facts) != self._last_facts
        self._last_facts = frozenset(facts)
        out.update(interactions=self.interactions, asked=asked, option_done=done_test,
                   option=None if self.option is None else self.option.value,
                   option_steps=self.executor.option_steps, plan=plan, facts=facts,
                   facts_changed=changed)
        self._facts_changed = changed
        return out

    def decision_info(self) -> dict:
        """What the next step's ask rule reads (asks()): the running option, whether its
        test passed on the last step, whether the last step's facts were new. The core's
        own state, so a restored state decides as the saved one would."""
        return {"option": None if self.option is None else self.option.value,
                "option_done": self._done_now, "facts_changed": self._facts_changed}


def starts_option(planned: Option | None, running: Option | None, done: bool) -> bool:
    """Whether an answer (or, in mode "options", a choice) starts an option afresh: another
    option than the running one, or the running one again once its termination test passed
    (habitat-lab's high-level policy calls a skill anew); the running option named while it
    still runs goes on (eq. 1's redundant ask)."""
    return planned is not None and (planned is not running or done)


def check_action(mode: str, action) -> None:
    """Raises naming the bad action and the allowed ones."""
    if mode == "options":
        if not (isinstance(action, (int, np.integer)) and 0 <= action < len(OPTIONS)):
            raise ValueError(f"action {action!r}; allowed: 0-{len(OPTIONS) - 1}, the "
                             f"options {[o.value for o in OPTIONS]}")
    elif action not in (NOT_ASK, ASK):
        raise ValueError(f"action {action!r}; allowed: 0 (not ask), 1 (ask)")


def observation_space(config: MediatorConfig) -> spaces.Dict:
    c = config
    keys = {
        "depth": spaces.Box(0.0, 1.0, (c.frames, c.depth_size, c.depth_size), np.float32),
        "sensors": spaces.Box(-10.0, 10.0, (c.frames * SENSOR_DIM,), np.float32),
        "option": spaces.Box(0.0, 1.0, (len(OPTIONS) + 1,), np.float32),
    }
    if c.option_status:  # (termination test passed, option steps / time limit)
        keys["status"] = spaces.Box(0.0, 1.0, (2,), np.float32)
    if c.fact_input:  # (the facts now, the facts at the last ask), multi-hot over FACTS
        keys["facts"] = spaces.Box(0.0, 1.0, (2 * len(FACTS),), np.float32)
    if c.mark_forced:  # 1 where the next decision is forced (forced_decision)
        keys["forced"] = spaces.Box(0.0, 1.0, (1,), np.float32)
    return spaces.Dict(keys)


def action_space(config: MediatorConfig) -> spaces.Discrete:
    return spaces.Discrete(2 if config.mode == "ask" else len(OPTIONS))


class MediatorEnv(gym.Env):
    """Observation: stacked depth (frames, S, S) and sensors (frames * 24), and the current
    option one-hot (5: none + 4 options); with option_status, also the option's termination
    test and elapsed share of its time limit (2). Action: 0 = keep the option, 1 = ask the planner.

    On ask, the translator describes the state, the planner answers; a new option starts after
    Reset Arm. Reward = stage rewards (1, 1, 5) - penalty * [ask and the option did not change]
    (paper eq. 1). Episodes end as PickPlaceEnv's do, or when an option exceeds its time limit.

    In mode "options" (the Never baseline) the action is the option itself (Discrete(4), in
    Option order), no planner is consulted, and the reward is the stage rewards alone.

    One env in this process, skills included; `mediator.vec_env.VecMediatorEnv` runs many
    (the same MediatorCore in worker processes, the learned actor batched here).
    """

    metadata = {"render_modes": []}

    def __init__(self, planner: PlanFn | None, config: MediatorConfig | None = None,
                 skills: dict[Option, Skill] | None = None) -> None:
        self.config = c = config or MediatorConfig()
        if planner is None and c.mode == "ask":
            raise ValueError("mode 'ask' needs a planner; only mode 'options' runs without one")
        self.planner = planner
        self.skills = skills or {o: scripted_skill(o, c.skill_definitions) for o in OPTIONS}
        self.core = MediatorCore(c, self.skills, on_step=self._on_step)
        self.env = self.core.env
        self.observation_space = observation_space(c)
        self.action_space = action_space(c)
        # Called after every PickPlaceEnv step (Reset Arm steps included), e.g. to record video.
        self.on_env_step: Callable[[], None] | None = None
        # The last step's planner cost record (PLAN_COST_FIELDS), None if it did not ask.
        self.last_plan_cost: dict | None = None

    @property
    def option(self) -> Option | None:
        return self.core.option

    @property
    def interactions(self) -> int:
        return self.core.interactions

    @property
    def steps(self) -> int:
        return self.core.steps

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.last_plan_cost = None
        return self.core.reset(seed=seed, options=options)

    def step(self, action: int):
        check_action(self.config.mode, action)
        if self.config.mode == "options":
            asked, planned, plan = False, OPTIONS[int(action)], None
        else:
            asked = asks(self.config, action, self.core.decision_info())
            planned = plan = None
            self.last_plan_cost = None
            if asked:
                result = self.planner(self.core.facts(), self.option)
                planned = result.option
                plan, self.last_plan_cost = split_plan_record(result)
        ended = self.core.decide(asked, planned, plan)
        return ended if ended is not None else self.core.act()

    def close(self) -> None:
        self.core.close()

    def _on_step(self, env, label, reward, info) -> None:
        if self.on_env_step is not None:
            self.on_env_step()

