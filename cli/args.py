"""Argument types and flag groups shared by the commands: checked ints, output paths, the engine."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.config_args import setting
from when2ask_manip.skills.names import NAV_STOP_GATES, PICK_GRIP_GATES, SKILL_RULE, SKILL_RULES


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


# the fields a command sets
ENGINE_FLAGS = ("num_envs", "workers", "torch_threads", "groups", "worker_backend",
                "ray_address", "skill_forward")


def add_engine_args(p: argparse.ArgumentParser, num_envs: int | None = None) -> None:
    """--num-envs, --workers, --torch-threads, --groups, --worker-backend, --ray-address,
    --skill-forward: generated from EngineConfig (its defaults, docs and bounds, checked as
    they parse; `num_envs` overrides that default)."""
    from when2ask_manip.config_args import add_config_args
    from when2ask_manip.engine import EngineConfig

    add_config_args(p.add_argument_group("rollout engine"), EngineConfig, only=ENGINE_FLAGS,
                    defaults={} if num_envs is None else {"num_envs": num_envs},
                    check_bounds=True)


def engine_config(args: argparse.Namespace):
    """The EngineConfig of add_engine_args's flags."""
    from when2ask_manip.config_args import config_from_args
    from when2ask_manip.engine import EngineConfig

    return config_from_args(EngineConfig, args)


@dataclass(frozen=True)
class SkillRulesFlags:
    """Which rules the learned skills run under: the --skill-rules regime and, where a command
    offers them, the gate overrides (add_skill_rules_arg)."""

    # the learned skills' regime: gated (the shipped stop and grip gates beside the networks),
    # network (no gates: the skills end on their own outputs, as the paper's) or habitat (no
    # gates, skills on habitat-lab's own definitions: docs/habitat_regime.md)
    skill_rules: str = setting(SKILL_RULE, choices=tuple(SKILL_RULES))
    # learned navigate: also stop where this rule holds, instead of the regime's (in_hand:
    # Navigate(table) with the apple in hand; halt: that, and where the sensed test holds with
    # the base commanded still; sensed: wherever the sensed test holds; none: the network's
    # stop output alone)
    nav_stop_gate: str | None = setting(None, choices=NAV_STOP_GATES)
    # learned pick: also close the grip where this rule holds, instead of the regime's (hold:
    # with the apple held, as Habitat masks the release; auto: that, and where the sensed apple
    # is within the grasp radius; none: the network's grip output alone)
    pick_grip_gate: str | None = setting(None, choices=PICK_GRIP_GATES)


def add_skill_rules_arg(p: argparse.ArgumentParser, gate_flags: bool = False,
                        default: str | None = None) -> None:
    """--skill-rules (default: `default`, else skills.names.SKILL_RULE); with gate_flags also
    --nav-stop-gate and --pick-grip-gate, which override the regime's gate of that skill
    (skill_gates). Generated from SkillRulesFlags."""
    from when2ask_manip.config_args import add_config_args

    add_config_args(p, SkillRulesFlags, only=None if gate_flags else ("skill_rules",),
                    defaults={} if default is None else {"skill_rules": default})


def skill_gates(args: argparse.Namespace) -> tuple[str, str]:
    """(nav_stop_gate, pick_grip_gate): the --skill-rules regime's, each replaced by its
    explicit flag where one was given."""
    from when2ask_manip.skills.names import skill_rule_gates

    nav, pick = skill_rule_gates(args.skill_rules)
    nav = getattr(args, "nav_stop_gate", None) or nav
    pick = getattr(args, "pick_grip_gate", None) or pick
    return nav, pick
