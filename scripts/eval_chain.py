"""Runs the actor's skills in the fixed option order (no LLM) on a split and writes the rates."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.cli.args import add_engine_args, add_skill_rules_arg, engine_config, skill_gates
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.rules import evaluate_chain, fixed_order_plan
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
from when2ask_manip.skills.actor import ACTORS
from when2ask_manip.skills.names import regime_label, skill_rule_definitions
from when2ask_manip.specs import SPLIT_SIZES, write_json_atomic


@dataclass(frozen=True)
class EvalChainArgs:
    """The script's own settings (its flags; the skills' regime and the engine's from theirs)."""

    # scripted experts or the shipped learned skills
    actor: str = setting("scripted", choices=ACTORS)
    split: str = setting("test", choices=tuple(sorted(SPLIT_SIZES)))  # the episode specs
    episodes: int | None = setting(None, low=1)  # episodes (none: every spec of the split)
    seed: int = setting(0, low=0)  # reset seed of the first episode
    # rendered depth side (the learned skills block-average it)
    depth_size: int = setting(64, low=1)
    # learned: this file for that skill instead of the shipped one (repeatable), e.g.
    # navigate=runs/cand/skill_navigate.pt
    checkpoint: tuple[str, ...] = ()
    out: Path | None = None  # the rates' JSON (none: results/<actor>_chain.json)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, EvalChainArgs, check_bounds=True, types={"out": Path},
                    defaults={"checkpoint": []},
                    flag_kwargs={"checkpoint": {"action": "append", "metavar": "SKILL=PATH"}})
    add_engine_args(parser)
    add_skill_rules_arg(parser, gate_flags=True)
    args = parser.parse_args()
    nav_gate, pick_gate = skill_gates(args)
    checkpoints = {}
    for item in args.checkpoint:
        skill, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            parser.error(f"--checkpoint {item!r}: give SKILL=PATH with an existing file")
        checkpoints[skill] = Path(path)
    n = args.episodes or SPLIT_SIZES[args.split]
    out = args.out or Path(f"results/{args.actor}_chain.json")
    env = VecMediatorEnv(fixed_order_plan,
                         MediatorConfig(split=args.split, depth_size=args.depth_size,
                                        skill_definitions=skill_rule_definitions(
                                            args.skill_rules)),
                         actor=args.actor, checkpoints=checkpoints or None,
                         engine=engine_config(args),
                         nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)
    try:
        summary = evaluate_chain(env, n, args.seed)
    finally:
        env.close()
    summary = {"split": args.split, "actor": args.actor, "depth_size": args.depth_size,
               "checkpoints": {k: str(v) for k, v in checkpoints.items()},
               "skill_rules": regime_label(args.actor, args.skill_rules),
               "nav_stop_gate": nav_gate if args.actor == "learned" else "none",
               "pick_grip_gate": pick_gate if args.actor == "learned" else "none",
               **summary}
    write_json_atomic(out, summary)
    print(json.dumps({k: v for k, v in summary.items() if k != "per_episode"}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
