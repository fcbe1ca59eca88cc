"""The training commands, train-skill, train-mediator and train-task-mediator: every flag
generated from the run's config dataclass."""

from __future__ import annotations

import argparse
import importlib
import json

from when2ask_manip.config_args import add_config_args, config_from_args

# command -> (module, config class, training function, help); imported only when the command
# runs or shows its help, since the skill trainer pulls in the simulator.
TRAIN_COMMANDS = {
    "train-skill": ("when2ask_manip.skills.train", "TrainSkillConfig", "train_skill",
                    "train one skill (navigate, pick, place): DAgger warm start, then PPO"),
    "train-mediator": ("when2ask_manip.mediator.tasks.pickplace.train", "TrainMediatorConfig",
                       "train_mediator",
                       "train the asking policy (when2ask) or the Never baseline with PPO"),
    "train-task-mediator": ("when2ask_manip.mediator.tasks.minigrid.experiment",
                            "TrainTaskConfig", "train_minigrid",
                            "train the asking policy on a MiniGrid room (--task "
                            "minigrid-<room>) with PPO"),
}


def _run(args: argparse.Namespace) -> int:
    module, cls_name, fn_name, _ = TRAIN_COMMANDS[args.command]
    mod = importlib.import_module(module)
    cls = getattr(mod, cls_name)
    print(json.dumps(getattr(mod, fn_name)(config_from_args(cls, args)), indent=1))
    return 0


def add_train_parser(sub: argparse._SubParsersAction, command: str,
                     with_flags: bool) -> argparse.ArgumentParser:
    module, cls_name, _, help_text = TRAIN_COMMANDS[command]
    p = sub.add_parser(command, help=help_text, description=help_text)
    if with_flags:  # the fields the run decides itself (its module's DERIVED) are no flags;
        # its module's ALIASES: the older spellings of some
        mod = importlib.import_module(module)
        add_config_args(p, getattr(mod, cls_name), exclude=getattr(mod, "DERIVED", ()),
                        aliases=getattr(mod, "ALIASES", None))
    p.set_defaults(func=_run)
    return p


def register(sub: argparse._SubParsersAction, command: str | None) -> None:
    """`command`: the one being run (None: build every command's flags)."""
    for name in TRAIN_COMMANDS:
        add_train_parser(sub, name, with_flags=command is None or command == name)
