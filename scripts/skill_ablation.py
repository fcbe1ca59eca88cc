"""What each training stage bought: test success of the expert, the warm start, warm start + PPO
and PPO from scratch, per skill, from the run folders train_skill.py wrote."""

from __future__ import annotations

import argparse
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.skills.evaluate import evaluate_skill


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--skills", default="navigate,pick,place")
    parser.add_argument("--runs", type=Path, default=Path("runs/skills"),
                        help="holds <skill>/ (warm start + PPO) and <skill>_scratch/ runs")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", default="a,random,b,c,d",
                        help="which rows: a, random, b, c, d")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", type=Path, default=Path("results/skill_ablation.json"))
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
