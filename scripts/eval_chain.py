"""Runs the actor's skills in the fixed option order (no LLM) on a split and writes the rates."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tqdm import tqdm

from skills.actor import ACTORS, make_actor
from skills.chain import run_chain, summarize
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.specs import SPLIT_SIZES, write_json_atomic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--actor", default="scripted", choices=ACTORS,
                        help="scripted experts or the shipped learned skills")
    parser.add_argument("--split", default="test", choices=sorted(SPLIT_SIZES))
    parser.add_argument("--episodes", type=int, default=None, help="default: every spec")
    parser.add_argument("--seed", type=int, default=0, help="reset seed of the first episode")
    parser.add_argument("--out", type=Path, default=None,
                        help="default: results/<actor>_chain.json")
    args = parser.parse_args()
    n = args.episodes or SPLIT_SIZES[args.split]
    out = args.out or Path(f"results/{args.actor}_chain.json")
    # Learned skills see the head depth camera (256 px, pooled); experts need no pixels.
    env = PickPlaceEnv(split=args.split, use_depth=args.actor == "learned")
    skills = make_actor(args.actor)
    results = [run_chain(env, seed=args.seed + i, spec_index=i % SPLIT_SIZES[args.split],
                         skills=skills)
               for i in tqdm(range(n), desc=f"{args.actor} chain ({args.split})")]
    env.close()
    summary = {"split": args.split, "actor": args.actor, **summarize(results),
               "per_episode": [r.to_dict() for r in results]}
    write_json_atomic(out, summary)
    print(json.dumps({k: v for k, v in summary.items() if k != "per_episode"}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
