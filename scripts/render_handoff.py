"""Side-by-side mp4 of one test episode under Hard-coded and When2Ask, replayed from the records of
the runs that stepped it (their env actions), options and asks overlaid.

With --left-report and --right-report (two `evaluate --json` reports made with --replay-seeds)
it replays an episode of those runs: the video is the reported run's, whatever engine made it.
Otherwise it evaluates both on the rollout engine here (test episode --seed, or the first
--search ones, their actions kept) and renders the first where Hard-coded fails after a
hand-off and When2Ask gets further."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, replace
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.cli.args import (
    add_engine_args,
    add_skill_rules_arg,
    engine_config,
    skill_gates,
)
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.mediator.baselines import HardCodedMediator
from when2ask_manip.mediator.checkpoint import WhenToAskMediator, mediator_sizes
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.results_table import load_report
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.handoff_video import (
    replayed_pair,
    write_handoff_video,
)
from when2ask_manip.mediator.tasks.pickplace.shipped import shipped_policy
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.skills.actor import ACTORS
from when2ask_manip.skills.names import skill_rule_definitions


@dataclass(frozen=True)
class RenderHandoffArgs:
    """The script's own settings (its flags; the skills' regime and the engine from theirs)."""

    seed: int | None = setting(None, low=0)  # the test episode (reset seed s, spec s mod 100)
    # to render; none: the first of --search where Hard-coded fails and When2Ask gets further
    search: int = setting(40, low=1)  # test episodes 0 .. N-1 to search (no --seed)
    actor: str = setting("learned", choices=ACTORS)  # the skills: scripted or learned
    checkpoint: Path | None = None  # asking policy (none: the one shipped for --actor)
    stride: int = setting(2, low=1)  # record every n-th step
    out: Path = Path("results/handoff.mp4")  # the video
    # two evaluate --json reports with replay records (--replay-seeds): the episode --seed
    # (none: the first replayed one where the left fails and the right gets further) replayed
    left_report: Path | None = None
    right_report: Path | None = None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, RenderHandoffArgs, check_bounds=True,
                    types={"checkpoint": Path, "out": Path, "left_report": Path,
                           "right_report": Path})
    add_engine_args(parser)
    add_skill_rules_arg(parser)
    args = parser.parse_args()
    if (args.left_report is None) != (args.right_report is None):
        raise SystemExit("give both --left-report and --right-report, or neither")
    if args.left_report is not None:
        left, right = load_report(args.left_report), load_report(args.right_report)
        sources = {"replayed_from": [str(args.left_report), str(args.right_report)]}
    else:
        left, right = evaluate_both(args)
        sources = {"actor": args.actor, "skill_rules": args.skill_rules}
    report = replay_pair(left, right, args.seed, args.stride, args.out)
    write_json_atomic(args.out.with_suffix(".json"), {**report, **sources})
    print(json.dumps({k: report[k] for k in ("video", "seed", "spec_index")}))


def evaluate_both(args: argparse.Namespace) -> tuple[dict, dict]:
    """Hard-coded's and When2Ask's reports on the engine, every episode's actions kept."""
    nav_gate, pick_gate = skill_gates(args)
    planner = Planner(PlannerConfig())
    right = WhenToAskMediator(args.checkpoint or shipped_policy("when2ask", args.actor,
                                                                args.skill_rules),
                              deterministic=True)  # its most likely action, as evaluate
    first, episodes = (0, args.search) if args.seed is None else (args.seed, 1)
    mediator = MediatorConfig(split="test", ask_on_termination=True,
                              skill_definitions=skill_rule_definitions(args.skill_rules),
                              replay_seeds=tuple(range(first, first + episodes)),
                              **mediator_sizes(right.meta))
    venv = VecMediatorEnv(planner.plan, mediator, actor=args.actor,
                          engine=replace(engine_config(args),
                                         num_envs=min(args.num_envs, episodes)),
                          plan_many=planner.plan_many, nav_stop_gate=nav_gate,
                          pick_grip_gate=pick_gate)
    try:
        return tuple(evaluate(venv, p, episodes, first)
                     for p in (HardCodedMediator(), right))  # type: ignore[return-value]
    finally:
        venv.close()


def replay_pair(left: dict, right: dict, seed: int | None, stride: int, out: Path) -> dict:
    """The side-by-side video of one episode replayed from two reports' records: --seed, or
    the first replayed one where the left fails and the right gets further (else the first)."""
    if left["split"] != right["split"]:
        raise SystemExit(f"the reports are on different splits: {left['split']!r}, "
                         f"{right['split']!r}")
    chosen = replayed_pair(left["episodes"], right["episodes"], seed)
    if chosen is None:
        raise SystemExit(f"no episode{'' if seed is None else f' of seed {seed}'} has replay "
                         "records in both reports: evaluate both with --replay-seeds S")
    a, b, failure = chosen
    info = write_handoff_video(out, a, b, MediatorConfig(split=left["split"]),
                               (f"{left['method']} ({a['end']})", right["method"]), stride)
    return {**info, "handoff_failure": failure,
            "methods": [left["method"], right["method"]]}


if __name__ == "__main__":
    main()
