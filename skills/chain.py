"""Runs skills in a fixed option order on PickPlaceEnv, with Reset Arm between options."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import TASK_ORDER, Option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.catalog import scripted_skill
from when2ask_manip.skills.executor import OnStep, OptionExecutor
from when2ask_manip.stats import wilson_interval


@dataclass
class EpisodeResult:
    """What one chained episode achieved."""

    spec_index: int  # episode spec in the env's split
    seed: int  # reset seed
    stage1: bool = False  # apple picked up
    stage2: bool = False  # reached the sink holding it
    stage3: bool = False  # placed in the sink (success)
    steps: int = 0  # control steps taken
    end: str = ""  # why it ended: success, apple_dropped, option_timeout:<option>, horizon, ...
    option_steps: dict[str, int] = field(default_factory=dict)  # steps spent in each option

    def to_dict(self) -> dict:
        return asdict(self)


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


def run_chain(env: PickPlaceEnv, seed: int, spec_index: int | None = None,
              skills: dict[Option, Skill] | None = None,
              order: Sequence[Option] = TASK_ORDER,
              on_step: OnStep | None = None) -> EpisodeResult:
    """One episode: each option in `order` runs until its termination test fires; an option
    that exceeds its time limit ends the episode (as in the paper). `on_step(env, label, reward,
    info)` is called after every step (e.g. to record video frames)."""
    result: EpisodeResult | None = None

    def record(env_: PickPlaceEnv, label: str, reward: float, info: dict) -> None:
        result.steps += 1
        result.option_steps[label] = result.option_steps.get(label, 0) + 1
        for k in ("stage1", "stage2", "stage3"):
            setattr(result, k, bool(info[k]))
        if on_step is not None:
            on_step(env_, label, reward, info)

    executor = OptionExecutor(env, skills or {o: scripted_skill(o) for o in order}, record)
    _, info = executor.reset(seed=seed,
                             options=None if spec_index is None else {"spec_index": spec_index})
    result = EpisodeResult(spec_index=info["spec_index"], seed=seed)
    for option in order:
        seg = executor.run(option)
        if seg.ended is not None:
            result.end = episode_end(seg.info, seg.ended == "terminated")
            return result
    result.end = "plan_finished"
    return result


def summarize(results: Sequence[EpisodeResult]) -> dict:
    """Stage success rates (with 95 % Wilson intervals) and mean steps over episodes."""
    n = len(results)
    out: dict = {"episodes": n}
    for k in ("stage1", "stage2", "stage3"):
        hits = sum(getattr(r, k) for r in results)
        out[k] = hits / n if n else 0.0
        out[f"{k}_ci95"] = wilson_interval(hits, n)
    out["mean_steps"] = float(np.mean([r.steps for r in results])) if n else 0.0
    ends: dict[str, int] = {}
    for r in results:
        ends[r.end] = ends.get(r.end, 0) + 1
    out["ends"] = ends
    return out
