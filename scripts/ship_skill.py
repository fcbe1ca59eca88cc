"""Ships a trained skill run: an int8 checkpoint without the optimizer in
assets/checkpoints/skill_<name>.pt (skill_<name>_habitat.pt for one trained on habitat-lab's
definitions), evaluated on the test specs under the definitions it was trained on, and a JSON
beside it (training command, steps, wall time, the shipped file's test success)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, config_flags, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import load_skill_policy, save_skill, skill_payload
from when2ask_manip.skills.evaluate import evaluate_skill
from when2ask_manip.skills.names import SKILL_RULE, skill_rule_gates


@dataclass(frozen=True)
class ShipSkillArgs:
    """The script's own settings (its flags besides the run folder)."""

    checkpoint: str = "last.pt"  # file in the run folder
    episodes: int = setting(200, low=1)  # eval-skill episodes of the shipped file
    seed: int = setting(0, low=0)  # reset seed of the first episode
    # write the int8 file (and its JSON) here instead of the shipped
    # assets/checkpoints/skill_<name>.pt: a candidate to compare first
    out: Path | None = None
    # also write the shipped file's whole eval-skill report (episodes included) here, e.g.
    # for scripts/handoff_matrix.py to reuse
    report: Path | None = None


def _train_command(config: dict) -> str:
    from when2ask_manip.skills.train import DERIVED, TrainSkillConfig

    # the engine's workers and threads and resume say how the run was executed, not what it
    # trained (its number of envs does: the data depends on it)
    how = tuple(f"engine.{f.name}" for f in fields(EngineConfig) if f.name != "num_envs")
    flags = config_flags(TrainSkillConfig, config, skip=("resume", *how, *DERIVED))
    return "python scripts/train_skill.py " + " ".join(flags)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path, help="a train_skill.py --out-dir folder")
    add_config_args(parser, ShipSkillArgs, check_bounds=True,
                    types={"out": Path, "report": Path})
    args = parser.parse_args()
    source = args.run / args.checkpoint
    policy, payload = load_skill_policy(source)
    skill = payload["skill"]
    definitions = payload["config"].get("env", {}).get("definitions", "benchmark")
    target = args.out or shipped_skill_checkpoint(skill, definitions)
    target.parent.mkdir(parents=True, exist_ok=True)
    slim = skill_payload(policy, skill, payload["config"], payload["step"], payload["git_sha"],
                         weights="int8", extra={"wall_s": payload.get("wall_s")})
    save_skill(target, slim)
    # The figure is the shipped (int8) file's, the one eval-skill reproduces; the fp32 source
    # on the first 10 episodes shows what quantisation changed.
    # habitat's skills run with their regime's rules (no gates); the benchmark's with the gates
    nav_gate, pick_gate = skill_rule_gates("habitat" if definitions == "habitat" else SKILL_RULE)
    gates = {"nav_stop_gate": nav_gate, "pick_grip_gate": pick_gate,
             "definitions": definitions}
    report = evaluate_skill(skill, target, args.episodes, args.seed, split="test", threads=2,
                            **gates)
    check = evaluate_skill(skill, source, min(10, args.episodes), args.seed, split="test",
                           threads=1, **gates)
    rules = " --skill-rules habitat" if definitions == "habitat" else ""
    meta = {"checkpoint": target.name, "skill": skill, "training_command":
            _train_command(payload["config"]), "source": f"{source} ({args.checkpoint})",
            "steps": payload["step"], "wall_time_s": payload.get("wall_s"),
            "git_sha": payload["git_sha"],
            "test": {k: report[k] for k in ("n", "seed", "success_rate", "ci95", "mean_steps",
                                            "ms_per_step")},
            "fp32_source_first_10": check["success_rate"],
            "definitions": definitions,
            "test_command": f"when2ask-manip eval-skill --skill {skill}{rules} --episodes "
                            f"{args.episodes} --seed {args.seed} --json",
            "size_bytes": target.stat().st_size}
    write_json_atomic(target.with_suffix(".json"), meta)
    if args.report is not None:
        write_json_atomic(args.report, report)
    print(f"{skill}: {report['success_rate']:.1%} over {args.episodes} test episodes -> {target} "
          f"({meta['size_bytes'] / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
