"""The hand-off matrix on the test specs: each skill from its own start distribution (eval-skill)
beside the same skill in the fixed-order chain, for the learned skills and the scripted experts.
Each part is written to --out-dir as it finishes and reused when it is there (resumable)."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from when2ask_manip.atomic import write_json_atomic, write_text_atomic
from when2ask_manip.cli.args import (
    add_engine_args,
    add_skill_rules_arg,
    engine_config,
    skill_gates,
)
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.handoff import handoff_matrix, matrix_markdown
from when2ask_manip.mediator.tasks.pickplace.rules import evaluate_chain, fixed_order_plan
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
from when2ask_manip.skills.actor import ACTORS, shipped_skill_checkpoint
from when2ask_manip.skills.evaluate import evaluate_skill
from when2ask_manip.skills.names import SKILL_RULE, regime_label, skill_rule_definitions
from when2ask_manip.skills.skill_env import SKILLS


@dataclass(frozen=True)
class HandoffMatrixArgs:
    """The script's own settings (its flags; the skills' regime and the engine's from theirs)."""

    actors: tuple[str, ...] = setting(tuple(ACTORS), choices=ACTORS)  # whose matrix to measure
    chain_episodes: int = setting(100, low=1)  # episodes of the fixed-order chain
    skill_episodes: int = setting(200, low=1)  # episodes of each skill from its own start
    seed: int = setting(0, low=0)  # reset seed of the first episode
    # the chain's rendered depth side (as scripts/eval_chain.py)
    chain_depth_size: int = setting(64, low=1)
    out_dir: Path = Path("results/handoff")  # where each part and the matrix are written
    # skills whose own-start evaluation is not run (their cells: n 0)
    skip_own_start: tuple[str, ...] = setting((), choices=SKILLS)


def _cached(path: Path, make, episodes: int) -> dict:
    if path.exists():
        report = json.loads(path.read_text())
        n = report.get("n", report.get("episodes"))
        # Reused as it is: each matrix cell shows its own episode count.
        print(f"reusing {path} ({n} episodes" + (f", not {episodes}" if n != episodes else "")
              + ")")
        return report
    report = make()
    write_json_atomic(path, report)
    print(f"wrote {path}")
    return report


def _skill_report(args: argparse.Namespace, actor: str, skill: str) -> dict:
    definitions = skill_rule_definitions(args.skill_rules)
    who = "scripted" if actor == "scripted" else shipped_skill_checkpoint(skill, definitions)
    with tqdm(total=args.skill_episodes, desc=f"{actor} {skill}", unit="ep") as bar:
        nav_gate, pick_gate = skill_gates(args)
        return evaluate_skill(skill, who, args.skill_episodes, args.seed,
                              threads=args.torch_threads, num_envs=args.num_envs,
                              workers=args.workers, progress=lambda _: bar.update(),
                              nav_stop_gate=nav_gate, pick_grip_gate=pick_gate,
                              definitions=definitions)


def _chain_report(args: argparse.Namespace, actor: str) -> dict:
    nav_gate, pick_gate = skill_gates(args)
    env = VecMediatorEnv(fixed_order_plan, MediatorConfig(
        split="test", depth_size=args.chain_depth_size,
        skill_definitions=skill_rule_definitions(args.skill_rules)), actor=actor,
        engine=engine_config(args),
        nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)
    try:
        return {"actor": actor, "depth_size": args.chain_depth_size,
                "skill_rules": regime_label(actor, args.skill_rules),
                **evaluate_chain(env, args.chain_episodes, args.seed)}
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, HandoffMatrixArgs, check_bounds=True, types={"out_dir": Path},
                    defaults={"actors": list(ACTORS), "skip_own_start": []},
                    flag_kwargs={"actors": {"nargs": "+"}, "skip_own_start": {"nargs": "*"}})
    add_engine_args(parser)
    add_skill_rules_arg(parser)
    args = parser.parse_args()
    matrices = {}
    for actor in args.actors:
        # the files of another regime than the default carry its name (the scripted
        # experts' where their definitions differ)
        label = regime_label(actor, args.skill_rules)
        tag = actor if label in ("scripted", SKILL_RULE) else f"{actor}_{args.skill_rules}"
        reports = {skill: _cached(args.out_dir / f"{tag}_{skill}.json",
                                  lambda a=actor, k=skill: _skill_report(args, a, k),
                                  args.skill_episodes)
                   for skill in SKILLS if skill not in args.skip_own_start}
        chain = _cached(args.out_dir / f"{tag}_chain.json",
                        lambda a=actor: _chain_report(args, a), args.chain_episodes)
        matrices[tag] = handoff_matrix(chain["per_episode"], reports)
    write_json_atomic(args.out_dir / "matrix.json", matrices)
    markdown = matrix_markdown(matrices)
    write_text_atomic(args.out_dir / "matrix.md", markdown + "\n")
    print(markdown)


if __name__ == "__main__":
    main()
