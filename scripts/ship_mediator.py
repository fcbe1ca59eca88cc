"""Ships a trained asking-policy run: its asking_policy.pt (or never_policy.pt) copied to the
method's shipped file for the run's actor, and a JSON beside it (training command, steps, wall
time, curves, and the summary of an `evaluate` report of that file on the test specs)."""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_atomic, write_json_atomic
from when2ask_manip.config_args import add_config_args, config_flags, nest_config
from when2ask_manip.mediator.methods import RUN_FILES
from when2ask_manip.mediator.tasks.pickplace.shipped import shipped_policy
from when2ask_manip.mediator.tasks.pickplace.train import DERIVED, TrainMediatorConfig


def train_command(config: dict) -> str:
    """The train-mediator command line of a run_config.json (its non-default flags; either
    config form: nest_config)."""
    flags = config_flags(TrainMediatorConfig, config, skip=("resume", *DERIVED))
    config = nest_config(TrainMediatorConfig, config)
    # Said even where they are the default: defaults move.
    said = {"skill_rules": config.get("skill_rules"),
            "mediator.ask_on_termination": config["mediator"].get("ask_on_termination")}
    for name, value in said.items():
        flag = name.replace("_", "-")
        if value is None or any(f.startswith((f"--{flag}", f"--no-{flag}")) for f in flags):
            continue
        if isinstance(value, bool):
            flags.append(f"--{flag}" if value else f"--no-{flag}")
        else:
            flags.append(f"--{flag} {value}")
    return "when2ask-manip train-mediator " + " ".join(flags)


@dataclass(frozen=True)
class ShipMediatorArgs:
    """The script's settings (its flags besides the run folder)."""

    report: Path | None = None  # an evaluate --json file of this run's policy on the test specs
    test_command: str | None = None  # the command that wrote it
    note: str = ""  # one line on what the run was


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path, help="a train-mediator --out-dir folder")
    add_config_args(parser, ShipMediatorArgs, types={"report": Path},
                    required=("report", "test_command"))
    args = parser.parse_args()
    config = nest_config(TrainMediatorConfig,
                         json.loads((args.run / "run_config.json").read_text()))
    training = json.loads((args.run / "training.json").read_text())
    report = json.loads(args.report.read_text())
    source = args.run / RUN_FILES[config["method"]]
    dest = shipped_policy(config["method"], config["actor"], config.get("skill_rules"))
    if report.get("checkpoint") and Path(report["checkpoint"]).resolve() != source.resolve():
        raise SystemExit(f"{args.report} evaluated {report['checkpoint']}, not {source}")
    write_atomic(dest, lambda tmp: shutil.copyfile(source, tmp), suffix=".pt")
    n = len(report["episodes"])
    write_json_atomic(dest.with_suffix(".json"), {
        "checkpoint": dest.name, "actor": config["actor"],
        "skill_rules": config.get("skill_rules", "gated") if config["actor"] == "learned"
        else "scripted",
        "ask_on_termination": config["mediator"].get("ask_on_termination", False),
        "kind": "when2ask_asking_policy" + (" (the Never option policy: it picks options, "
                                            "no LLM)" if config["method"] == "never" else ""),
        "note": args.note, "training_command": train_command(config),
        "planner": "SmolLM2-135M-Instruct + the shipped LoRA adapter (score)",
        "steps": training["steps"], "wall_time_s": training["wall_time_s"],
        "seeds_trained": [config["seed"]], "git_sha": training["git_sha"],
        f"test_{n}_episodes_{'argmax' if report['method'].endswith('(argmax)') else 'sampled'}":
            report["summary"], "test_command": args.test_command,
        "curves": json.loads((args.run / "curves.json").read_text()),
    })
    print(f"wrote {dest} and {dest.with_suffix('.json')}")


if __name__ == "__main__":
    main()
