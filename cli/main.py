"""The `when2ask-manip` parser and entry point."""

from __future__ import annotations

import argparse
import sys

from when2ask_manip.cli import episodes, planner, train


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Every subcommand; `command` (the one being run) limits the flags that need their
    module imported (the training commands', the demo's) to that one (None: all of them)."""
    parser = argparse.ArgumentParser(prog="when2ask-manip", description=(
        "Mobile Pick&Place on MuJoCo where a robot learns when to ask an LLM planner."))
    sub = parser.add_subparsers(dest="command", required=True)
    episodes.register(sub, command)
    planner.register(sub)
    train.register(sub, command)
    return parser


def main(argv: list[str] | None = None) -> int:
    from when2ask_manip.planner.http_client import PlannerUnavailable

    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), "")
    args = build_parser(command).parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, PlannerUnavailable) as err:
        # Bad input or an unreachable server: one clear line, no traceback.
        print(f"when2ask-manip {args.command}: error: {err}", file=sys.stderr)
        return 2
