"""Side-by-side mp4 of one test episode under Hard-coded and When2Ask, options and asks overlaid.

Without --spec it evaluates both on the first --search test episodes (the rollout engine) and
renders the first where Hard-coded fails after a hand-off and When2Ask gets further."""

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
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.mediator.tasks.pickplace.handoff_video import (
    pick_handoff_failure,
    write_handoff_video,
)
from when2ask_manip.mediator.tasks.pickplace.shipped import shipped_policy
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.skills.actor import ACTORS, make_actor
from when2ask_manip.skills.names import skill_rule_definitions


@dataclass(frozen=True)
class RenderHandoffArgs:
    """The script's own settings (its flags; the skills' regime and the search's engine from
    theirs)."""

    spec: int | None = setting(None, low=0)  # render this test spec index (none: search)
    seed: int | None = setting(None, low=0)  # reset seed (none: --spec)
    search: int = setting(40, low=1)  # episodes to search (no --spec)
    actor: str = setting("learned", choices=ACTORS)  # the skills: scripted or learned
    checkpoint: Path | None = None  # asking policy (none: the one shipped for --actor)
    stride: int = setting(2, low=1)  # record every n-th step
    out: Path = Path("results/handoff.mp4")  # the video


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, RenderHandoffArgs, check_bounds=True,
                    types={"checkpoint": Path, "out": Path})
    add_engine_args(parser)  # the search's engine
    add_skill_rules_arg(parser)
    args = parser.parse_args()
    nav_gate, pick_gate = skill_gates(args)
    planner = Planner(PlannerConfig())
    left = HardCodedMediator()
    right = WhenToAskMediator(args.checkpoint or shipped_policy("when2ask", args.actor,
                                                                args.skill_rules),
                              deterministic=True)  # its most likely action, as evaluate
    definitions = skill_rule_definitions(args.skill_rules)
    mediator = MediatorConfig(split="test", ask_on_termination=True,
                              skill_definitions=definitions, **mediator_sizes(right.meta))
    if args.spec is not None:
        seed, spec = (args.spec if args.seed is None else args.seed), args.spec
    else:
        venv = VecMediatorEnv(planner.plan, mediator, actor=args.actor,
                              engine=replace(engine_config(args),
                                             num_envs=min(args.num_envs, args.search)),
                              plan_many=planner.plan_many, nav_stop_gate=nav_gate,
                              pick_grip_gate=pick_gate)
        try:
            runs = [evaluate(venv, p, args.search, 0)["episodes"] for p in (left, right)]
        finally:
            venv.close()
        found = pick_handoff_failure(*runs)
        if found is None:
            raise SystemExit(f"no episode among the first {args.search} where Hard-coded fails "
                             "after a hand-off and When2Ask gets further; pass --spec to "
                             "render one anyway")
        seed, spec = found["seed"], found["spec_index"]
    env = MediatorEnv(planner.plan, mediator, skills=make_actor(
        args.actor, nav_stop_gate=nav_gate, pick_grip_gate=pick_gate,
        definitions=definitions))
    report = write_handoff_video(args.out, env, left, right, seed, spec, args.stride)
    env.close()
    write_json_atomic(args.out.with_suffix(".json"), {**report, "actor": args.actor,
                                                       "skill_rules": args.skill_rules})
    print(json.dumps({k: report[k] for k in ("video", "seed", "spec_index")}))


if __name__ == "__main__":
    main()
