"""One Pick&Place env's side of the mediator MDP (env, option executor, frames, eq. 1, info),
without the planner or learned-policy forwards, so that it can live in a worker process."""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np

from when2ask_manip.mediator.protocol import (
    AskingCore,
    FactsWatch,
    option_one_hot,
    starts_option,
)
from when2ask_manip.mediator.tasks.pickplace.asks import AskHistogram, ask_label, goal_distance
from when2ask_manip.mediator.tasks.pickplace.replay import core_env
from when2ask_manip.mediator.tasks.pickplace.translator import (
    NOISE_STREAM,
    noisy_facts,
    paraphrased_facts,
    translate,
)
from when2ask_manip.options import Option
from when2ask_manip.planner.vocabulary import FACTS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.catalog import option_succeeded
from when2ask_manip.skills.executor import OptionExecutor, Segment, episode_end

if TYPE_CHECKING:  # (mediator.env imports this module)
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig

OPTIONS = list(Option)


class MediatorCore(AskingCore):
    """One env's side of the mediator MDP, without the planner and without learned-policy
    forwards, so that it can live in a worker process: the PickPlaceEnv, the option executor
    (Reset Arm, termination tests, time limits), the frame stack, the eq. 1 reward, the info.

    A mediator step is `decide(asked, planned, plan_record)` (the ask's penalty and the
    option switch, Reset Arm included) and then `act(action)` (one step of the option; None
    lets a scripted skill act here). `skills` maps each option to a Skill; ExternalSkill
    marks the options whose actions come from outside (the batched learned actor)."""

    fact_vocabulary = FACTS  # what fact_input's multi-hots are over

    def __init__(self, config: MediatorConfig, skills: dict[Option, Skill],
                 on_step=None) -> None:
        self.config = c = config
        self.env = core_env(c)
        self.executor = OptionExecutor(self.env, skills, on_step, keep_frames=c.frames)
        self._pending: Segment | None = None
        self._episodes = -1  # resets so far, for the noise of unseeded (training) episodes
        self._ask_log: list[list] | None = None  # a replay seed's asks (reset)

    @property
    def option(self) -> Option | None:
        return self.executor.option

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict]:
        _, info = self.executor.reset(seed=seed, options=options)
        self.reset_asks()
        self.steps = 0
        self.seed = seed
        self._pending = None
        self._done_now = False  # the running option's termination test passed on the last step
        # The options run, in order, with how each ended: "done" (its termination test had
        # passed when the next started), "switched" (left before), or the episode's end; and
        # "success": whether its sub-goal held when its test last passed (skills/termination).
        self.trace: list[dict] = []
        self._done = False
        self.ask_hist = AskHistogram()  # where this episode asked (asks.py)
        self._episodes += 1
        # The noise draws from the episode alone: its seed, or (training's unseeded resets)
        # its spec and how many episodes this core has run.
        self._episode_key = (seed,) if seed is not None \
            else (self.env.episode_spec.index, self._episodes, 1)
        self._noise_rng = np.random.default_rng([NOISE_STREAM, *self._episode_key])
        self._noisy: tuple[int, list[str]] | None = None
        # A replay seed's record keeps its env actions and its asks ([env step, label]).
        replayed = seed is not None and seed in self.config.replay_seeds
        self.executor.action_log = [] if replayed else None
        self._ask_log = [] if replayed else None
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
                "trace": copy.deepcopy(self.trace), "ask_kinds": dict(self.ask_kinds),
                "ask_hist": copy.deepcopy(self.ask_hist.counts),
                "noise": (copy.deepcopy(self._noise_rng.bit_generator.state),
                          self._noisy),
                "episode_key": self._episode_key, "asked_facts": self._asked_facts.copy(),
                "facts_watch": self._watch.get_state()}

    def set_state(self, state: dict) -> tuple[dict[str, np.ndarray], list[str]]:
        """Restores get_state's dict; returns the mediator observation and the facts."""
        self.executor.set_state(state["executor"])
        self.seed, self.interactions = state["seed"], state["interactions"]
        self.steps, self._done_now, self._done = state["steps"], state["done_now"], state["done"]
        self.trace = copy.deepcopy(state["trace"])
        self.ask_kinds = dict(state["ask_kinds"])
        self.ask_hist = AskHistogram()
        self.ask_hist.counts = copy.deepcopy(state["ask_hist"])
        rng_state, self._noisy = state["noise"]
        self._episode_key = state["episode_key"]
        self._asked_facts = state["asked_facts"].copy()
        self._watch = FactsWatch.from_state(state["facts_watch"])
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
        logged = (self.executor.env_steps, self.option, self.decision_info()) \
            if asked and self._ask_log is not None else None
        if self.option is not None:  # the decision was taken while this option ran
            self.ask_hist.add(self.option, self.executor.option_steps,
                              goal_distance(self.option, self.env.privileged_state()), asked)
        if asked:  # its count and eq. 1's penalty
            seg.reward -= self.count_ask(planned, self._vocabulary_facts)
        if starts_option(planned, self.option, self._done_now):
            if self.trace:
                self.trace[-1]["end"] = "done" if self._done else "switched"
            self.trace.append({"option": planned.value, "steps": 0, "end": "",
                               "success": False})
            self._done = False
            switch = self.executor.start(planned)
            seg.reward += switch.reward
            seg.info = switch.info
            if switch.ended is not None:  # (the episode ended in the switch's Reset Arm)
                self._log_ask(logged, planned)
                return self._finish(seg.reward, seg.info, switch.ended, done_test=False)
        self._log_ask(logged, self.option)
        self._pending = seg
        return None

    def _log_ask(self, logged: tuple | None, after: Option | None) -> None:
        """A replay seed's ask: the env step it came before and what it did (ask_label;
        `after`: the option it started, or the one running on)."""
        if logged is not None:
            at, before, decision = logged
            self._ask_log.append([at, ask_label(before, after, decision,
                                                self.config.ask_on_termination)])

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
                "asks": dict(self.ask_kinds), "ask_hist": self.ask_hist.counts,
                **self._replay_record()}

    def _replay_record(self) -> dict:
        """{"replay": every env step's action, its label run-length coded ([label, steps]),
        the asks ([env step, label]), the apple's and the base's final poses} for a replay
        seed's episode, else {}."""
        log = self.executor.action_log
        if log is None:
            return {}
        runs: list[list] = []
        for label, _ in log:
            if runs and runs[-1][0] == label:
                runs[-1][1] += 1
            else:
                runs.append([label, 1])
        state = self.env.privileged_state()  # where the replay must end
        return {"replay": {"actions": [a.tolist() for _, a in log], "labels": runs,
                           "asks": [list(a) for a in self._ask_log],
                           "final": {"apple_pos": state.apple_pos.tolist(),
                                     "base_pose": state.base_pose.tolist()}}}

    def observation(self) -> dict[str, np.ndarray]:
        frames = self.executor.frames
        depth = np.stack([f["depth"][..., 0] for f in frames])  # (frames, R, R)
        if self.config.render != self.config.depth_size:
            k = self.config.render // self.config.depth_size
            s = self.config.depth_size
            depth = depth.reshape(len(frames), s, k, s, k).mean(axis=(2, 4))
        obs = {"depth": depth,
               "sensors": np.concatenate([f["sensors"] for f in frames]),
               "option": option_one_hot(OPTIONS, self.option)}
        limit = self.executor.skills[self.option].time_limit if self.option else 1
        return self.protocol_obs(obs, self._done_now, self.executor.option_steps, limit,
                                 self._vocabulary_facts)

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
        changed = self._watch.see(facts)
        out.update(interactions=self.interactions, asked=asked, option_done=done_test,
                   option=None if self.option is None else self.option.value,
                   option_steps=self.executor.option_steps, plan=plan, facts=facts,
                   facts_changed=changed, facts_pending=self._watch.pending)
        return out

    def decision_info(self) -> dict:
        """What the next step's ask rule reads (asks()): the running option, whether its
        test passed on the last step, its steps, whether the last step's facts were new and
        whether they differ from those at the last ask. The core's own state, so a restored
        state decides as the saved one would."""
        return {"option": None if self.option is None else self.option.value,
                "option_done": self._done_now, "option_steps": self.executor.option_steps,
                "facts_changed": self._watch.changed, "facts_pending": self._watch.pending}
