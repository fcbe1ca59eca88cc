"""Fine-tunes the bundled planner (LoRA) on observations from the training specs only."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.config_args import add_config_args, config_from_args, setting
from when2ask_manip.mediator.tasks.pickplace.rules import chain_episode, fixed_order_env
from when2ask_manip.mediator.tasks.pickplace.translator import translate
from when2ask_manip.paths import assets_dir
from when2ask_manip.planner.finetune import FinetuneConfig, train_lora
from when2ask_manip.planner.free_phrasings import TEMPLATES, free_queries
from when2ask_manip.planner.planner import ADAPTER_DIR
from when2ask_manip.planner.vocabulary import correct_option

# The training specs the shipped adapter was fine-tuned on (the split's first 32; it now holds
# 1,000 layouts for the skills, whose translator outputs these already cover).
PLANNER_TRAIN_SPECS = 32


def training_observations(every: int = 5) -> list:
    """Distinct translator outputs every `every` env steps along the scripted fixed-order
    chain on each training spec (rules.chain_episode: the mediator env under Hard-coded)."""
    env = fixed_order_env(split="train")
    seen: dict[tuple[str, ...], None] = {}

    def record(env, label, reward, info):
        state = env.privileged_state()
        if state.step % every == 0:
            seen.setdefault(tuple(translate(state)))

    for k in range(PLANNER_TRAIN_SPECS):
        chain_episode(env, seed=k, spec_index=k, on_step=record)
    env.close()
    return [(list(f), correct_option(f)) for f in seen]


@dataclass(frozen=True)
class FinetuneOutArgs:
    """Where the adapter goes and what else it reads (the flags besides FinetuneConfig's)."""

    out: Path | None = None  # the adapter's folder (None: the shipped assets/planner one)
    # free-form sets (free_phrasings.TEMPLATES keys) whose sentences it is also tuned on,
    # as fact lists drawn afresh (seeds 1..free_seeds: other lists than planner-eval's
    # seed-0 ones); the other sets stay held out
    free_phrasings: tuple[str, ...] = setting((), choices=tuple(TEMPLATES))
    free_seeds: int = setting(4, low=1)  # lists drawn per set: 320 per seed


def free_examples(phrasings: tuple[str, ...], seeds: int) -> list:
    """(free-form facts, right option) lists of these sets, drawn with seeds 1..seeds."""
    return [pair for name in phrasings for seed in range(1, seeds + 1)
            for pair in free_queries(seed=seed, templates=name)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, FinetuneConfig)
    add_config_args(parser, FinetuneOutArgs, types={"out": Path}, check_bounds=True)
    args = parser.parse_args()
    config = config_from_args(FinetuneConfig, args)
    observations = training_observations()
    for facts, answer in observations:
        print(f"{answer.value:<20} {facts}")
    written = free_examples(args.free_phrasings, args.free_seeds)
    out = args.out or assets_dir() / ADAPTER_DIR
    meta = train_lora(observations, out, config, written=written)
    meta["free_phrasings"] = list(args.free_phrasings)
    print(json.dumps(meta, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
