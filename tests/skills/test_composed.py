"""The habitat regime's composed mobile Pick: Navigate's network drives until it stops, then
the arm-only Pick's network works from there, base still (skills.learned.ComposedStepper)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from when2ask_manip.options import Option
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import composed_payload, load_skill_policy, save_skill
from when2ask_manip.skills.learned import ComposedSkillPolicy, ComposedStepper, make_stepper
from when2ask_manip.skills.skill_env import MOBILE_ACTION_INDEX, SkillEnv, SkillEnvConfig

BASE = [MOBILE_ACTION_INDEX.index(d) for d in (0, 1, 2)]
ARM = [MOBILE_ACTION_INDEX.index(d) for d in range(3, 10)]


@pytest.fixture(scope="module")
def composed(tmp_path_factory):
    """A composed Pick in a folder beside links to the shipped Navigate and Pick."""
    folder = tmp_path_factory.mktemp("composed")
    for skill in ("navigate", "pick"):
        (folder / f"skill_{skill}.pt").symlink_to(shipped_skill_checkpoint(skill))
    path = folder / "skill_pick_habitat.pt"
    save_skill(path, composed_payload(folder / "skill_navigate.pt", folder / "skill_pick.pt",
                                      "test"))
    return path


def test_a_composed_checkpoint_names_its_parts_and_loads_them(composed):
    policy, payload = load_skill_policy(composed)
    assert isinstance(policy, ComposedSkillPolicy) and policy.action_dim == 11
    assert payload["composed"] == {"drive": "skill_navigate.pt", "arm": "skill_pick.pt"}
    assert composed.stat().st_size < 10_000  # names the weights, does not copy them
    assert isinstance(make_stepper(policy, "pick", 2), ComposedStepper)
    (composed.parent / "skill_pick.pt").rename(composed.parent / "moved.pt")
    try:
        with pytest.raises(FileNotFoundError, match="skill_pick.pt"):
            load_skill_policy(composed)
    finally:
        (composed.parent / "moved.pt").rename(composed.parent / "skill_pick.pt")
    with pytest.raises(ValueError, match="takes a navigate and a pick or place"):
        composed_payload(composed.parent / "skill_pick.pt", composed.parent / "skill_pick.pt",
                         "test")


def test_it_drives_then_picks_with_the_base_still(composed):
    """Test episode 0 from habitat's Pick start (about 1 m out): the drive phase moves the
    base and keeps the arm still, one switch, then the arm phase keeps the base still, and
    the apple is picked. A slot's state (phase included) moves to another slot exactly."""
    policy, _ = load_skill_policy(composed)
    stepper = ComposedStepper(policy, n=2)
    env = SkillEnv(SkillEnvConfig(skill="pick", split="test", depth_size=128,
                                  definitions="habitat"))
    try:
        obs, _ = env.reset(seed=0)
        stepper.reset([0, 1])
        phases, info = [], {}
        for _ in range(300):
            a = stepper.act([0], obs["depth"][None], obs["sensors"][None], [Option.PICK])[0]
            phases.append(bool(stepper._arm_phase[0]))
            if phases[-1]:
                assert np.all(a[BASE] == 0)
            else:
                assert np.all(a[ARM] == 0)
            if len(phases) == 60:  # mid-episode: copy slot 0 into slot 1
                stepper.set_slot(1, stepper.get_slot(0))
                both = stepper.act([0, 1], np.repeat(obs["depth"][None], 2, 0),
                                   np.repeat(obs["sensors"][None], 2, 0), [Option.PICK] * 2)
                assert np.allclose(both[0], both[1], atol=1e-5)
                a = both[0]
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        assert info.get("success") is True
        switches = np.flatnonzero(np.diff(np.array(phases, dtype=int)))
        assert len(switches) == 1 and not phases[0] and phases[-1]
    finally:
        env.close()


def test_the_composed_skill_checks_its_parts():
    from when2ask_manip.skills.checkpoint import build_policy

    nav, pick = build_policy("navigate"), build_policy("pick")
    with pytest.raises(ValueError, match="a composed pick takes a Navigate network"):
        ComposedSkillPolicy(pick, pick, "pick")
    with pytest.raises(ValueError, match="pick or place, not 'navigate'"):
        ComposedSkillPolicy(nav, pick, "navigate")
    assert torch.equal(ComposedStepper(ComposedSkillPolicy(nav, pick, "pick"))._arm_phase,
                       torch.zeros(1, dtype=torch.bool))
