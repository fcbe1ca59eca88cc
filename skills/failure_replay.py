"""What the failure-replay scripts share: their command line (a checkpoint and its eval-skill
report) and the replay of its failed episodes on the engine's episode loop."""

from __future__ import annotations

import argparse
import gzip
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from when2ask_manip.engine import run_schedule
from when2ask_manip.options import Option


def parse_failure_replay_args(skill: str, description: str | None
                              ) -> tuple[argparse.Namespace, dict]:
    """--checkpoint, --report (an `eval-skill --out` report of `skill` on the test split, plain
    or gzipped JSON), --torch-threads, --out -> (the arguments, the report); torch's threads
    are set. A report of another skill or split is a usage error naming what it holds."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--checkpoint", type=Path, required=True, help=f"a {skill} checkpoint")
    parser.add_argument("--report", type=Path, required=True,
                        help="its eval-skill --out report (.json or .json.gz): the failed "
                             "episodes are traced")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(args.torch_threads)
    opener = gzip.open if args.report.suffix == ".gz" else open
    with opener(args.report, "rt") as f:
        report = json.load(f)
    if report["skill"] != skill or report["split"] != "test":
        parser.error(f"--report {args.report}: a {skill} test report is needed, got "
                     f"{report['skill']!r} on {report['split']!r}")
    return args, report


def replay_options(report: dict, episode: dict) -> dict | None:
    """The reset options that replay `episode` of an eval-skill report: its spec, where the
    report ran the one episode schedule; none for a report from before it (its specs were
    drawn by the env's generator, which a reset with the seed alone draws again)."""
    if report.get("schedule") == "episode_schedule":
        return {"spec_index": int(episode["spec_index"])}
    return None


class StepTrace(Protocol):
    """What one replayed episode records: made at its reset, told each step's observation and
    action before the step and the env after it, asked for its record at the end."""

    option: Option  # the option the skill runs

    def before(self, obs: dict, action: np.ndarray) -> None: ...

    def after(self) -> None: ...

    def record(self, info: dict, truncated: bool) -> dict: ...


class _ReplayLane:
    """One SkillEnv in this process as engine.run_schedule's lane: the learned skill acts by
    its most likely action (`stepper`, batch 1) and each episode's StepTrace watches it."""

    def __init__(self, env: Any, stepper: Any,
                 new_trace: Callable[[Any, int, dict, dict], StepTrace]) -> None:
        self.env, self.stepper, self.new_trace = env, stepper, new_trace

    def start(self, episodes: dict) -> None:
        ((_, (seed, options)),) = episodes.values()
        self.obs, info = self.env.reset(seed=seed, options=options)
        self.stepper.reset([0])
        self.trace = self.new_trace(self.env, seed, self.obs, info)

    def step(self, lanes: list[int]) -> dict[int, dict]:
        obs = self.obs
        action = self.stepper.act([0], obs["depth"][None], obs["sensors"][None],
                                  [self.trace.option])[0]
        self.trace.before(obs, action)
        self.obs, _, terminated, truncated, info = self.env.step(action)
        self.trace.after()
        if terminated or truncated:
            return {0: self.trace.record(info, bool(truncated))}
        return {}


def replay_failures(env: Any, stepper: Any, report: dict,
                    new_trace: Callable[[Any, int, dict, dict], StepTrace]) -> list[dict]:
    """Each failed episode of `report` replayed as it ran (replay_options) on `env`, traced by
    `new_trace(env, seed, obs, info)`; the traces' records in the report's order, each
    printed as a JSON line as it ends."""
    failed = [e for e in report["episodes"] if not e["success"]]
    schedule = [(e["seed"], replay_options(report, e)) for e in failed]
    return run_schedule(_ReplayLane(env, stepper, new_trace), 1, schedule,
                        lambda record: print(json.dumps(record), flush=True))
