"""Pick&Place's planner rules in place of the LLM (the ground truth, the fixed task order) and the
fixed-order chain of the actor's skills, one episode in this process or many on the engine."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from when2ask_manip.mediator.evaluate import evaluate, run_episode
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
from when2ask_manip.options import TASK_ORDER, Option
from when2ask_manip.planner.vocabulary import correct_option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.executor import OnStep
from when2ask_manip.stats import wilson_interval


@dataclass
class RulePlan:
    """A planner answer from a rule, no LLM (the fixed task order, the ground truth)."""

    option: Option

    def to_dict(self) -> dict:
        return {"option": self.option.value, "latency_s": 0.0, "cache_hit": False}


def rule_planner(facts: list[str], current: Option | None) -> RulePlan:
    """The ground-truth rule in place of the LLM (benchmarks and tests of the engine: the
    LLM's cost is the planner benchmark's; its cache makes repeated facts free anyway)."""
    return RulePlan(correct_option(facts))


def fixed_order_plan(facts: list[str], current: Option | None) -> RulePlan:
    """The option after `current` in TASK_ORDER (the first before any; the last stays): with
    the Hard-coded asking policy this is the fixed-order chain, run by the rollout engine."""
    if current is None:
        return RulePlan(TASK_ORDER[0])
    k = TASK_ORDER.index(current)
    return RulePlan(TASK_ORDER[min(k + 1, len(TASK_ORDER) - 1)])


def fixed_order_env(split: str = "test", skills: dict[Option, Skill] | None = None,
                    depth_size: int = 8) -> MediatorEnv:
    """A one-process mediator env whose planner is fixed_order_plan: under Hard-coded
    (chain_episode) the fixed-order chain of `skills` (default: the scripted experts), each
    option until its termination test, Reset Arm between them, an option past its time limit
    ending the episode. `depth_size`: the asking policy's frames, which Hard-coded never reads
    (small, so rendering them costs little)."""
    return MediatorEnv(fixed_order_plan, MediatorConfig(split=split, depth_size=depth_size),
                       skills)


def chain_episode(env: MediatorEnv, seed: int, spec_index: int | None = None,
                  on_step: OnStep | None = None) -> dict:
    """One episode of the fixed-order chain on `env` (fixed_order_env's): its mediator record
    (stages, end, the options run). `on_step(env, label, reward, info)` is called after every
    PickPlaceEnv step, Reset Arm's included (a data collector, a video)."""
    from when2ask_manip.mediator.baselines import HardCodedMediator

    env.on_env_step = on_step
    try:
        return run_episode(env, HardCodedMediator(), seed, spec_index)
    finally:
        env.on_env_step = None


def evaluate_chain(env: VecMediatorEnv, episodes: int, seed: int = 0) -> dict:
    """The actor's skills in the fixed option order on `env` (built with fixed_order_plan):
    stage rates with 95 % intervals, mean env steps, and why episodes ended."""
    from when2ask_manip.mediator.baselines import HardCodedMediator

    report = evaluate(env, HardCodedMediator(), episodes, seed)
    records = report["episodes"]
    out: dict = {"episodes": len(records)}
    for k in ("stage1", "stage2", "stage3"):
        hits = sum(r[k] for r in records)
        out[k] = hits / len(records)
        out[f"{k}_ci95"] = wilson_interval(hits, len(records))
    out["mean_steps"] = float(np.mean([r["env_steps"] for r in records]))
    ends: dict[str, int] = {}
    for r in records:
        ends[r["end"]] = ends.get(r["end"], 0) + 1
    out["ends"] = ends
    out["engine"] = report["engine"]
    out["per_episode"] = records
    return out
