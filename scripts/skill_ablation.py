"""What each training stage bought: test success of the expert, the warm start, warm start + PPO
and PPO from scratch, per skill, from the run folders train_skill.py wrote."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.skills.evaluate import evaluate_skill


@dataclass(frozen=True)
class SkillAblationArgs:
    """The script's own settings (its flags)."""

    skills: str = "navigate,pick,place"  # the skills, comma-separated
    runs: Path = Path("runs/skills")  # holds <skill>/ (warm start + PPO) and <skill>_scratch/
    episodes: int = setting(50, low=1)  # episodes per row
    seed: int = setting(0, low=0)  # reset seed of the first episode
    variants: str = "a,random,b,c,d"  # which rows: a, random, b, c, d
    threads: int = setting(1, low=1)  # torch threads
    out: Path = Path("results/skill_ablation.json")  # the table's JSON


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, SkillAblationArgs, check_bounds=True,
                    types={"runs": Path, "out": Path})
    args = parser.parse_args()
    rows, report = [], {}
    for skill in args.skills.split(","):
        variants = {"a": ("(a) scripted expert", "scripted"),
                    "random": ("random actions", "random"),
                    "b": ("(b) DAgger warm start", args.runs / skill / "warm_start.pt"),
                    "c": ("(c) warm start + PPO", args.runs / skill / "last.pt"),
                    "d": ("(d) PPO from scratch", args.runs / f"{skill}_scratch" / "last.pt")}
        for key in args.variants.split(","):
            name, actor = variants[key]
            if isinstance(actor, Path) and not actor.is_file():
                print(f"skip {skill} {name}: {actor} missing")
                continue
            r = evaluate_skill(skill, actor, args.episodes, args.seed, threads=args.threads)
            lo, hi = r["ci95"]
            rows.append(f"| {skill} | {name} | {r['success_rate']:.1%} [{lo:.0%}, {hi:.0%}] | "
                        f"{r['mean_steps']:.0f} |")
            report[f"{skill}/{name}"] = {k: v for k, v in r.items() if k != "episodes"}
            print(rows[-1], flush=True)
    table = "\n".join(["| skill | policy | test success [95 % CI] | mean steps |",
                       "|---|---|---|---|", *rows])
    write_json_atomic(args.out, {"episodes": args.episodes, "seed": args.seed,
                                 "table": table, "results": report})
    print(table)


if __name__ == "__main__":
    main()
