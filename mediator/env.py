"""The mediator MDP: at every step, ask the LLM planner for an option or keep the current one."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mediator.translator import translate
from skills.base import Skill
from skills.experts import ResetArmExpert, scripted_skill
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.task import SENSOR_DIM

OPTIONS = list(Option)
NOT_ASK, ASK = 0, 1
MODES = ("ask", "options")
# A planner is anything that maps (facts, current option) to a result with an .option (and,
# for the cost record, .to_dict()): when2ask_manip.planner.Planner, or a stand-in in tests.
PlanFn = Callable[[list[str], Option | None], Any]


@dataclass(frozen=True)
class MediatorConfig:
    """The mediator MDP's knobs."""

    penalty: float = 0.1  # lambda of eq. 1: cost of an ask that returns the current option
    frames: int = 5  # stacked consecutive observations (the paper's five)
    depth_size: int = 64  # side of the head depth frames the asking policy sees (rendered so)
    split: str = "train"  # episode specs
    max_episode_steps: int = 1500  # PickPlaceEnv horizon
    mode: str = "ask"  # "ask": {keep, ask the planner}; "options": pick the option, no LLM (Never)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode={self.mode!r} is not allowed; use one of {MODES}")


class MediatorEnv(gym.Env):
    """Observation: stacked depth (frames, S, S) and sensors (frames * 24), and the current
    option one-hot (5: none + 4 options). Action: 0 = keep the option, 1 = ask the planner.

    On ask, the translator describes the state, the planner answers; a new option starts after
    Reset Arm. Reward = stage rewards (1, 1, 5) - penalty * [ask and the option did not change]
    (paper eq. 1). Episodes end as PickPlaceEnv's do, or when an option exceeds its time limit.

    In mode "options" (the Never baseline) the action is the option itself (Discrete(4), in
    Option order), no planner is consulted, and the reward is the stage rewards alone.
    """

    metadata = {"render_modes": []}

    def __init__(self, planner: PlanFn | None, config: MediatorConfig | None = None,
                 skills: dict[Option, Skill] | None = None) -> None:
        self.config = c = config or MediatorConfig()
        self.env = PickPlaceEnv(split=c.split, depth_size=c.depth_size,
                                max_episode_steps=c.max_episode_steps)
        if planner is None and c.mode == "ask":
            raise ValueError("mode 'ask' needs a planner; only mode 'options' runs without one")
        self.planner = planner
        self.skills = skills or {o: scripted_skill(o) for o in OPTIONS}
        self.reset_arm = ResetArmExpert()
        self.observation_space = spaces.Dict({
            "depth": spaces.Box(0.0, 1.0, (c.frames, c.depth_size, c.depth_size), np.float32),
            "sensors": spaces.Box(-10.0, 10.0, (c.frames * SENSOR_DIM,), np.float32),
            "option": spaces.Box(0.0, 1.0, (len(OPTIONS) + 1,), np.float32),
        })
        self.action_space = spaces.Discrete(2 if c.mode == "ask" else len(OPTIONS))
        self._frames: deque = deque(maxlen=c.frames)
        self.option: Option | None = None
        # Called after every PickPlaceEnv step (Reset Arm steps included), e.g. to record video.
        self.on_env_step: Callable[[], None] | None = None

    # --------------------------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = obs
        self._frames.clear()
        for _ in range(self.config.frames):  # the stack starts full of the first frame
            self._frames.append(obs)
        self.option = None
        self.option_steps = 0
        self.interactions = 0
        self.steps = 0
        return self._observation(), self._info(info, asked=False, plan=None, done_test=False)

    def step(self, action: int):
        reward, plan, chosen = 0.0, None, None
        if self.config.mode == "options":
            if not (isinstance(action, (int, np.integer)) and 0 <= action < len(OPTIONS)):
                raise ValueError(f"action {action!r}; allowed: 0-{len(OPTIONS) - 1}, the "
                                 f"options {[o.value for o in OPTIONS]}")
            asked, chosen = False, OPTIONS[int(action)]
        else:
            if action not in (NOT_ASK, ASK):
                raise ValueError(f"action {action!r}; allowed: 0 (not ask), 1 (ask)")
            asked = bool(action == ASK) or self.option is None  # no option yet: must ask
        info: dict = {}
        if asked:
            plan = self.planner(translate(self.env.privileged_state()), self.option)
            self.interactions += 1
            if plan.option is self.option:
                reward -= self.config.penalty
            else:
                chosen = plan.option
        if chosen is not None and chosen is not self.option:
            previous, self.option = self.option, chosen
            if previous is not None:
                reward_arm, ended, info = self._reset_arm()
                reward += reward_arm
                if ended:
                    return self._finish(reward, info, asked, plan, ended)
            self.skills[self.option].reset(self.env)
            self.option_steps = 0
        skill = self.skills[self.option]
        obs, r, terminated, truncated, info = self.env.step(skill.act(self._obs, self.env))
        self._push(obs)
        reward += r
        self.option_steps += 1
        done_test = skill.is_done(self.env.privileged_state(), info["stop"])
        ended = "terminated" if terminated else "truncated" if truncated else None
        if ended is None and self.option_steps >= skill.time_limit:
            ended, info["option_timeout"] = "truncated", self.option.value
        return self._finish(reward, info, asked, plan, ended, done_test)

    def close(self) -> None:
        self.env.close()

    # ----------------------------------------------------------------------------- helpers
    def _reset_arm(self) -> tuple[float, str | None, dict]:
        reward, info = 0.0, {}
        for _ in range(self.reset_arm.max_steps):
            if self.reset_arm.is_done(self.env.privileged_state()):
                break
            obs, r, terminated, truncated, info = self.env.step(self.reset_arm.act(self.env))
            self._push(obs)
            reward += r
            if terminated or truncated:
                return reward, "terminated" if terminated else "truncated", info
        return reward, None, info

    def _finish(self, reward: float, info: dict, asked: bool, plan, ended: str | None,
                done_test: bool = False):
        self.steps += 1
        if not info:
            info = {"stage1": False, "stage2": False, "stage3": False, "stage": 0}
        out = self._info(info, asked, plan, done_test)
        return (self._observation(), reward, ended == "terminated", ended == "truncated", out)

    def _push(self, obs: dict) -> None:
        self._obs = obs
        self._frames.append(obs)
        if self.on_env_step is not None:
            self.on_env_step()

    def _observation(self) -> dict[str, np.ndarray]:
        one_hot = np.zeros(len(OPTIONS) + 1, dtype=np.float32)
        one_hot[0 if self.option is None else 1 + OPTIONS.index(self.option)] = 1.0
        return {"depth": np.stack([f["depth"][..., 0] for f in self._frames]),
                "sensors": np.concatenate([f["sensors"] for f in self._frames]),
                "option": one_hot}

    def _info(self, info: dict, asked: bool, plan, done_test: bool) -> dict:
        keys = ("stage1", "stage2", "stage3", "stage", "sim_error", "option_timeout")
        out = {k: info[k] for k in keys if k in info}
        out.update(interactions=self.interactions, asked=asked, option_done=done_test,
                   option=None if self.option is None else self.option.value,
                   option_steps=self.option_steps,
                   plan=None if plan is None or not hasattr(plan, "to_dict") else plan.to_dict())
        return out
