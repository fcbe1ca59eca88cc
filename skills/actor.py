"""The actor: one Skill per option, scripted experts or the shipped learned checkpoints."""

from __future__ import annotations

from pathlib import Path

from when2ask_manip.options import Option
from when2ask_manip.paths import assets_dir
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.catalog import scripted_skill
from when2ask_manip.skills.checkpoint import load_skill_policy
from when2ask_manip.skills.learned import LearnedSkill
from when2ask_manip.skills.names import ACTORS, NAV_STOP_GATE, PICK_GRIP_GATE, SKILL_DEFINITIONS
from when2ask_manip.skills.policy import SkillPolicy
from when2ask_manip.skills.skill_env import SKILLS, skill_of


def shipped_skill_checkpoint(skill: str, definitions: str = "benchmark") -> Path:
    """Where the trained checkpoint of a skill ships: assets/checkpoints/skill_<name>.pt, or
    skill_<name>_habitat.pt for one trained on habitat-lab's definitions."""
    if skill not in SKILLS:
        raise ValueError(f"skill={skill!r} is not allowed; use one of {SKILLS}")
    if definitions not in SKILL_DEFINITIONS:
        raise ValueError(f"definitions={definitions!r} is not allowed; use one of "
                         f"{SKILL_DEFINITIONS}")
    tail = "" if definitions == "benchmark" else f"_{definitions}"
    return assets_dir() / "checkpoints" / f"skill_{skill}{tail}.pt"


def make_actor(kind: str = "scripted", checkpoints: dict[str, Path] | None = None,
               nav_stop_gate: str = NAV_STOP_GATE, pick_grip_gate: str = PICK_GRIP_GATE,
               definitions: str = "benchmark") -> dict[Option, Skill]:
    """A Skill for every option: the scripted experts of `definitions`, or learned policies
    (the checkpoints shipped for `definitions` unless `checkpoints` maps a skill name to
    another file) with the given gates (skills.learned.SkillStepper)."""
    if kind not in ACTORS:
        raise ValueError(f"actor={kind!r} is not allowed; use one of {ACTORS}")
    if kind == "scripted":
        return {o: scripted_skill(o, definitions) for o in Option}
    policies, _ = load_learned_policies(checkpoints, definitions)
    return {o: LearnedSkill(policies[skill_of(o)], skill_of(o), o, nav_stop_gate=nav_stop_gate,
                            pick_grip_gate=pick_grip_gate) for o in Option}


def load_learned_policies(checkpoints: dict[str, Path] | None = None,
                          definitions: str = "benchmark"
                          ) -> tuple[dict[str, SkillPolicy], dict[str, dict]]:
    """Every skill's policy and checkpoint payload: the files shipped for `definitions`
    unless `checkpoints` maps a skill name to another one."""
    checkpoints = checkpoints or {}
    bad = sorted(set(checkpoints) - set(SKILLS))
    if bad:
        raise ValueError(f"checkpoints for {bad}: no such skill; use {SKILLS}")
    paths = {name: Path(checkpoints.get(name, shipped_skill_checkpoint(name, definitions)))
             for name in SKILLS}
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"no skill checkpoint at {missing}; the {definitions!r} "
                                "skills are trained with when2ask-manip train-skill "
                                f"--env.definitions {definitions}")
    loaded = {name: load_skill_policy(path) for name, path in paths.items()}
    return {n: p for n, (p, _) in loaded.items()}, {n: d for n, (_, d) in loaded.items()}
