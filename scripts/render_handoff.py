"""Side-by-side mp4 of one test episode under Hard-coded and When2Ask, options and asks overlaid.

Without --spec it evaluates both on the first --search test episodes (the rollout engine) and
renders the first where Hard-coded fails after a hand-off and When2Ask gets further."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.cli.args import (
    add_engine_args,
    add_skill_rules_arg,
    engine_config,
    skill_gates,
)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--spec", type=int, default=None, help="render this test spec index")
    parser.add_argument("--seed", type=int, default=None, help="reset seed (default: --spec)")
    parser.add_argument("--search", type=int, default=40, help="episodes to search (no --spec)")
    parser.add_argument("--actor", default="learned", choices=ACTORS)
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="asking policy (default: the one shipped for --actor)")
    parser.add_argument("--stride", type=int, default=2, help="record every n-th step")
    add_engine_args(parser)  # the search's engine
    parser.add_argument("--out", type=Path, default=Path("results/handoff.mp4"))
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
