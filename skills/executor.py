"""The one option runner: an option to its termination test or time limit, Reset Arm between."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.experts import ResetArmExpert

RESET_ARM = "Reset Arm"  # the label of Reset Arm steps (in on_step calls and step counts)
# on_step(env, label, reward, info) runs after every env step: the option's or Reset Arm's.
OnStep = Callable[[PickPlaceEnv, str, float, dict], None]


class ExternalSkill(Skill):
    """An option whose actions come from outside the executor (a learned policy batched in
    another process); the executor still owns its termination test and time limit."""

    def reset(self, env: PickPlaceEnv | None) -> None:
        pass

    def get_state(self) -> dict:
        return {}  # its state lives where its actions come from

    def set_state(self, state: dict) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv) -> np.ndarray:
        raise RuntimeError(f"{self.option.value} acts outside this process: pass its action "
                           "to OptionExecutor.step")


@dataclass
class Segment:
    """What a run of env steps did: summed reward, how it ended, the last step's info."""

    reward: float = 0.0
    ended: str | None = None  # "terminated", "truncated" or None (the episode goes on)
    info: dict = field(default_factory=dict)  # the last env step's info ({} if none ran)
    steps: int = 0  # env steps taken


@dataclass
class OptionStep(Segment):
    """One control step of the running option."""

    done: bool = False  # the option's termination test passed after this step
    timeout: bool = False  # the option used up its time limit (and the episode ends)


class OptionExecutor:
    """Runs options on one PickPlaceEnv for the chain, the mediator and skill start states.

    `start(option)` runs Reset Arm first when another option ran before (as in the paper),
    then resets the option's skill; `step(action)` advances it one control step, with
    `action` from outside (a learned policy) or None (the skill acts here). An option that
    exceeds its time limit truncates the episode (info["option_timeout"]). The last
    `keep_frames` observations (every env step) stay in `frames`."""

    def __init__(self, env: PickPlaceEnv, skills: dict[Option, Skill],
                 on_step: OnStep | None = None, keep_frames: int = 1) -> None:
        self.env, self.skills, self.on_step = env, skills, on_step
        self.reset_arm = ResetArmExpert()
        self.frames: deque[dict[str, np.ndarray]] = deque(maxlen=max(1, keep_frames))
        self.option: Option | None = None
        self.option_steps = 0
        self.env_steps = 0  # env steps this episode, Reset Arm's included
        # (label, action) of every env step when a list (a faithful replay of the episode:
        # the env is deterministic given its reset and its actions); None keeps nothing
        self.action_log: list[tuple[str, np.ndarray]] | None = None

    @property
    def obs(self) -> dict[str, np.ndarray]:
        """The latest observation."""
        return self.frames[-1]

    def begin(self, obs: dict[str, np.ndarray]) -> None:
        """A new episode starts from `obs`, no option running; the frame store fills with it."""
        self.frames.clear()
        for _ in range(self.frames.maxlen or 1):
            self.frames.append(obs)
        self.option, self.option_steps, self.env_steps = None, 0, 0

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.begin(obs)
        return obs, info

    def get_state(self) -> dict:
        """The env's and the running option's state, the frame store and the counters
        (picklable); set_state on an executor over the same kind of env restores it."""
        return {"env": self.env.get_state(), "frames": list(self.frames),
                "option": self.option, "option_steps": self.option_steps,
                "env_steps": self.env_steps,
                "skills": {o: s.get_state() for o, s in self.skills.items()}}

    def set_state(self, state: dict) -> None:
        self.env.set_state(state["env"])
        self.frames.clear()
        self.frames.extend(state["frames"])
        self.option, self.option_steps = state["option"], state["option_steps"]
        self.env_steps = state["env_steps"]
        for option, skill_state in state["skills"].items():
            self.skills[option].set_state(skill_state)

    def start(self, option: Option) -> Segment:
        """Switches to `option`: Reset Arm if an option ran before, then the skill's reset.
        Returns the Reset Arm segment; if the episode ended in it, the option did not start."""
        seg = self.run_reset_arm() if self.option is not None else Segment()
        if seg.ended is None:
            self.option, self.option_steps = option, 0
            self.skills[option].reset(self.env)
        return seg

    def run_reset_arm(self) -> Segment:
        """The Reset Arm move (joint space, bounded steps), gripper kept as it is."""
        seg = Segment()
        for _ in range(self.reset_arm.max_steps):
            if self.reset_arm.is_done(self.env.privileged_state()):
                break
            self._advance(self.reset_arm.act(self.env), RESET_ARM, seg)
            if seg.ended:
                break
        return seg

    def step(self, action: np.ndarray | None = None) -> OptionStep:
        """One control step of the running option; `action` None lets its skill act."""
        if self.option is None:
            raise RuntimeError("no option is running: call start(option) first")
        skill = self.skills[self.option]
        if action is None:
            action = skill.act(self.obs, self.env)
        out = OptionStep()
        self._advance(action, self.option.value, out)
        self.option_steps += 1
        out.done = skill.is_done(self.env.privileged_state(), out.info["stop"])
        # An option whose test passes on its last allowed step has finished, not timed out.
        if out.ended is None and not out.done and self.option_steps >= skill.time_limit:
            out.ended, out.timeout = "truncated", True
            out.info["option_timeout"] = self.option.value
        return out

    def run(self, option: Option) -> Segment:
        """`option` from its start to its termination test, its time limit or the episode's
        end (Reset Arm first if an option ran before): the fixed-order chain's unit."""
        seg = self.start(option)
        if seg.ended is not None:
            return seg
        while True:
            out = self.step()
            seg.reward += out.reward
            seg.steps += out.steps
            seg.info = out.info
            if out.ended is not None:
                seg.ended = out.ended
                return seg
            if out.done:
                return seg

    def _advance(self, action: np.ndarray, label: str, seg: Segment) -> None:
        if self.action_log is not None:
            self.action_log.append((label, np.array(action, dtype=np.float64)))
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.frames.append(obs)
        self.env_steps += 1
        seg.reward += reward
        seg.steps += 1
        seg.info = info
        if terminated or truncated:
            seg.ended = "terminated" if terminated else "truncated"
        if self.on_step is not None:
            self.on_step(self.env, label, reward, info)


def episode_end(info: dict, terminated: bool) -> str:
    """Why an episode stopped, from its last step: success, sim_error, option_timeout:<option>,
    apple_dropped (the other termination) or horizon."""
    if info.get("stage3"):
        return "success"
    if "sim_error" in info:
        return "sim_error"
    if "option_timeout" in info:
        return f"option_timeout:{info['option_timeout']}"
    return "apple_dropped" if terminated else "horizon"
