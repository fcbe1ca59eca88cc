"""Makes the habitat regime's mobile Pick (or Place) from two shipped networks: Navigate's
drive to the object (until its stop output or its sensed success test with the base still),
then the arm-only skill (skills.learned.ComposedSkillPolicy), and scores
it as ship_skill.py does: assets/checkpoints/skill_<name>_habitat.pt and a JSON beside it."""

from __future__ import annotations

import argparse
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.cli.args import nonneg_int, positive_int
from when2ask_manip.paths import git_sha
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import composed_payload, save_skill
from when2ask_manip.skills.evaluate import evaluate_skill
from when2ask_manip.skills.names import skill_rule_gates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--skill", default="pick", choices=("pick", "place"))
    parser.add_argument("--drive", type=Path, default=shipped_skill_checkpoint("navigate"),
                        help="the Navigate checkpoint that drives (default: the shipped one)")
    parser.add_argument("--arm", type=Path, default=None,
                        help="the arm-only checkpoint (default: the shipped skill_<skill>.pt)")
    parser.add_argument("--episodes", type=positive_int, default=100)
    parser.add_argument("--seed", type=nonneg_int, default=0)
    parser.add_argument("--out", type=Path, default=None,
                        help="default: assets/checkpoints/skill_<skill>_habitat.pt")
    parser.add_argument("--report", type=Path, default=None,
                        help="also write the whole eval-skill report (episodes included)")
    args = parser.parse_args()
    arm = args.arm or shipped_skill_checkpoint(args.skill)
    out = args.out or shipped_skill_checkpoint(args.skill, "habitat")
    for part in (args.drive, arm):
        if part.parent.resolve() != out.parent.resolve():
            parser.error(f"{part} is not in {out.parent}: a composed checkpoint names its two "
                         "files, which must sit beside it")
    payload = composed_payload(args.drive, arm, git_sha())
    save_skill(out, payload)
    nav_gate, pick_gate = skill_rule_gates("habitat")  # as eval-skill --skill-rules habitat
    report = evaluate_skill(args.skill, str(out), episodes=args.episodes, seed=args.seed,
                            split="test", nav_stop_gate=nav_gate, pick_grip_gate=pick_gate,
                            definitions="habitat", num_envs=16, workers=2)
    if args.report is not None:
        write_json_atomic(args.report, report)
    report["actor"] = str(out)  # as given, not resolved
    summary = {k: v for k, v in report.items() if k != "episodes"}
    meta = {"checkpoint": out.name, "skill": args.skill, "definitions": "habitat",
            "composed_from": payload["composed"],
            "what": f"the habitat {args.skill}: the Navigate network drives to the object until "
                    "it stops (its stop output, or its sensed success test with the base "
                    f"commanded still), then the arm-only {args.skill} network works from "
                    "there, base still (a single network trained for it did not learn the "
                    "reach after the drive: docs/habitat_regime.md)",
            "git_sha": payload["git_sha"],
            "test_command": f"when2ask-manip eval-skill --skill {args.skill} --skill-rules "
                            f"habitat --episodes {args.episodes} --seed {args.seed}",
            "test": summary}
    write_json_atomic(out.with_suffix(".json"), meta)
    print(f"{out}: {summary['success_rate']:.1%} {summary['ci95']} over {args.episodes} "
          "test episodes")


if __name__ == "__main__":
    main()
