"""The actor: one Skill per option, scripted experts or the shipped learned checkpoints."""

from __future__ import annotations

from pathlib import Path

from skills.base import Skill
from skills.checkpoint import LearnedSkill, load_skill_policy
from skills.experts import scripted_skill
from skills.skill_env import SKILLS, skill_of
from when2ask_manip.options import Option
from when2ask_manip.paths import assets_dir

ACTORS = ("scripted", "learned")


def shipped_skill_checkpoint(skill: str) -> Path:
    """Where the trained checkpoint of a skill ships: assets/checkpoints/skill_<name>.pt."""
    if skill not in SKILLS:
        raise ValueError(f"skill={skill!r} is not allowed; use one of {SKILLS}")
    return assets_dir() / "checkpoints" / f"skill_{skill}.pt"


def make_actor(kind: str = "scripted", checkpoints: dict[str, Path] | None = None
               ) -> dict[Option, Skill]:
    """A Skill for every option: the scripted experts, or learned policies (the shipped
    checkpoints unless `checkpoints` maps a skill name to another file)."""
    if kind not in ACTORS:
        raise ValueError(f"actor={kind!r} is not allowed; use one of {ACTORS}")
    if kind == "scripted":
        return {o: scripted_skill(o) for o in Option}
    checkpoints = checkpoints or {}
    policies = {name: load_skill_policy(checkpoints.get(name, shipped_skill_checkpoint(name)))[0]
                for name in SKILLS}
    return {o: LearnedSkill(policies[skill_of(o)], skill_of(o), o) for o in Option}
