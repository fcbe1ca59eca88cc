"""Makes the habitat regime's mobile Pick (or Place) from two shipped networks: Navigate's
drive to the object (until its stop output or its sensed success test with the base still),
then the arm-only skill (skills.learned.ComposedSkillPolicy), and scores
it as ship_skill.py does: assets/checkpoints/skill_<name>_habitat.pt and a JSON beside it."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.paths import git_sha
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import composed_payload, save_skill
from when2ask_manip.skills.evaluate import evaluate_skill
from when2ask_manip.skills.names import skill_rule_gates


@dataclass(frozen=True)
class ComposeSkillArgs:
    """The script's own settings (its flags)."""

    skill: str = setting("pick", choices=("pick", "place"))  # the arm skill to compose
    drive: Path | None = None  # the Navigate checkpoint that drives (none: the shipped one)
    arm: Path | None = None  # the arm-only checkpoint (none: the shipped skill_<skill>.pt)
    episodes: int = setting(100, low=1)  # eval-skill episodes of the composed skill
    seed: int = setting(0, low=0)  # reset seed of the first episode
    out: Path | None = None  # the composed checkpoint (none: skill_<skill>_habitat.pt)
    report: Path | None = None  # also write the whole eval-skill report (episodes included)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, ComposeSkillArgs, check_bounds=True,
                    types={"drive": Path, "arm": Path, "out": Path, "report": Path})
    args = parser.parse_args()
    drive = args.drive or shipped_skill_checkpoint("navigate")
    arm = args.arm or shipped_skill_checkpoint(args.skill)
    out = args.out or shipped_skill_checkpoint(args.skill, "habitat")
    for part in (drive, arm):
        if part.parent.resolve() != out.parent.resolve():
            parser.error(f"{part} is not in {out.parent}: a composed checkpoint names its two "
                         "files, which must sit beside it")
    payload = composed_payload(drive, arm, git_sha())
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
