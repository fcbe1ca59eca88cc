"""Argument types and flag groups shared by the commands: checked ints, output paths, the engine."""

from __future__ import annotations

import argparse
from pathlib import Path


def positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} is not a positive int")
    return value


def nonneg_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is not allowed; it must be an int >= 0")
    return value


def out_file(*suffixes: str):
    """An output path checked before any work: not a directory, one of `suffixes`, and a
    parent folder that exists or can be made."""
    def parse(text: str) -> Path:
        path = Path(text)
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a directory; give a file path")
        if path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(
                f"{text} has suffix {path.suffix or '(none)'!r}; allowed: {', '.join(suffixes)}")
        for parent in path.absolute().parents:
            if parent.exists():
                if not parent.is_dir():
                    raise argparse.ArgumentTypeError(f"{text}: {parent} is a file, not a folder")
                break
        return path
    return parse


def add_engine_args(p: argparse.ArgumentParser, num_envs: int = 8) -> None:
    g = p.add_argument_group("rollout engine")
    g.add_argument("--num-envs", type=positive_int, default=num_envs,
                   help=f"envs stepped together, the learned skills batched over them "
                        f"({num_envs})")
    g.add_argument("--workers", type=nonneg_int, default=2,
                   help="worker processes holding the envs (2 for 2 cores; 0: in this process)")
    g.add_argument("--torch-threads", type=positive_int, default=2,
                   help="torch threads of the main process (the batched forwards)")


def engine_config(args: argparse.Namespace):
    from when2ask_manip.mediator.vec_env import EngineConfig

    return EngineConfig(num_envs=args.num_envs, workers=args.workers,
                        torch_threads=args.torch_threads)


def add_skill_rules_arg(p: argparse.ArgumentParser) -> None:
    from when2ask_manip.skills.names import SKILL_RULE, SKILL_RULES

    p.add_argument("--skill-rules", default=SKILL_RULE, choices=tuple(SKILL_RULES),
                   help="the learned skills' regime: gated (the shipped stop and grip gates "
                        "beside the networks; default) or network (no gates: the skills end on "
                        "their own outputs, as the paper's)")
