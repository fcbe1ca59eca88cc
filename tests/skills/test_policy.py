"""Skill policy shapes, recurrent-state masking, step-by-step == batched, checkpoint round trip."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from when2ask_manip.options import Option
from when2ask_manip.skills.checkpoint import (
    LearnedSkill,
    build_policy,
    load_skill,
    load_skill_policy,
    save_skill,
    skill_payload,
)
from when2ask_manip.skills.policy import DepthResNet
from when2ask_manip.skills.skill_env import option_one_hot

T, B = 6, 3


def _obs(T: int, B: int, size: int = 64, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    option = torch.as_tensor(option_one_hot(Option.PICK)).expand(T, B, 4)
    return {"depth": torch.rand(T, B, size, size, 1, generator=g),
            "sensors": torch.randn(T, B, 24, generator=g), "option": option}


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    p = build_policy("pick", hidden_size=64)
    # Non-trivial actor weights so that different inputs give visibly different actions.
    torch.nn.init.normal_(p.actor.weight, std=0.5)
    return p.eval()


def test_shapes(policy):
    mean, value, (h, c) = policy(_obs(T, B), torch.zeros(T, B, 8), torch.zeros(T, B,
                                 dtype=torch.bool), policy.initial_state(B))
    assert mean.shape == (T, B, 8) and value.shape == (T, B)
    assert h.shape == c.shape == (2, B, 64)


def test_resnet_pools_any_multiple_of_its_input():
    net = DepthResNet(base_planes=8, input_size=32)
    x = torch.rand(2, 1, 128, 128)
    pooled = torch.nn.functional.avg_pool2d(x, 4)
    assert torch.allclose(net(x), net(pooled), atol=1e-5)
    assert net(x).shape == (2, 64)


def test_state_is_masked_at_episode_start(policy):
    obs = _obs(T, B)
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[3] = True
    junk = tuple(torch.randn_like(s) * 3 for s in policy.initial_state(B))
    with torch.no_grad():
        mean, _, _ = policy(obs, torch.randn(T, B, 8), starts, junk)
        # From the start on, the history (state, previous action) must not matter.
        fresh, _, _ = policy({k: v[3:] for k, v in obs.items()}, torch.zeros(T - 3, B, 8),
                             torch.ones(T - 3, B, dtype=torch.bool), policy.initial_state(B))
        assert torch.allclose(mean[3:4], fresh[0:1], atol=1e-5)
        # Before the start, the junk state does matter (the test can fail).
        clean, _, _ = policy(obs, torch.randn(T, B, 8), starts, policy.initial_state(B))
        assert not torch.allclose(mean[:3], clean[:3], atol=1e-3)


def test_step_by_step_matches_batched(policy):
    """LearnedSkill (one step at a time, feeding back its own clipped action) gives the same
    actions as one batched forward over the sequence (the network's own: no grip gate, which
    random sensors would trip)."""
    obs = _obs(T, 1, seed=1)
    skill = LearnedSkill(policy, "pick", Option.PICK, pick_grip_gate="none")
    stepped = []
    for t in range(T):
        o = {k: v[t, 0].numpy() for k, v in obs.items()}
        stepped.append(skill.act_skill(o))
    stepped = np.stack(stepped)
    prev = torch.zeros(T, 1, 8)
    prev[1:, 0] = torch.as_tensor(stepped[:-1], dtype=torch.float32)
    starts = torch.zeros(T, 1, dtype=torch.bool)
    starts[0] = True
    with torch.no_grad():
        mean, _, _ = policy(obs, prev, starts, policy.initial_state(1))
    np.testing.assert_allclose(stepped, mean[:, 0].clamp(-1, 1).numpy(), atol=1e-5)


def test_checkpoint_round_trip(policy, tmp_path):
    path = tmp_path / "pick.pt"
    save_skill(path, skill_payload(policy, "pick", {"note": "test"}, step=7, git_sha="abc"))
    payload = torch.load(path, weights_only=True)  # plain values only
    assert payload["kind"] == "when2ask_skill_policy" and payload["step"] == 7
    loaded, _ = load_skill_policy(path)
    obs = _obs(T, B)
    args = (torch.zeros(T, B, 8), torch.zeros(T, B, dtype=torch.bool))
    with torch.no_grad():
        a, _, _ = policy(obs, *args, policy.initial_state(B))
        b, _, _ = loaded(obs, *args, loaded.initial_state(B))
    assert torch.equal(a, b)
    skill = load_skill(path)
    assert skill.option is Option.PICK and skill.time_limit == 300


def test_bad_checkpoints_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_skill_policy(tmp_path / "nope.pt")
    torch.save({"kind": "something else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a skill checkpoint"):
        load_skill_policy(tmp_path / "other.pt")


def test_navigate_skill_rejects_a_pick_option(policy):
    with pytest.raises(ValueError, match="Pick"):
        LearnedSkill(policy, "navigate", Option.PICK)


def test_refresh_states_chains_chunks_in_collection_order(policy):
    """Chunk r + 1 of env i starts from the state chunk r of env i ended in."""
    from when2ask_manip.skills.ppo import refresh_states

    n, T2 = 2, 4
    obs = _obs(T2, 2 * n, seed=3)
    data = {k: v.numpy() for k, v in obs.items()}
    data["prev_actions"] = np.zeros((T2, 2 * n, 8), np.float32)
    data["starts"] = np.zeros((T2, 2 * n), bool)
    data["starts"][0, :n] = True
    data["h0"] = np.full((2, 2 * n, 64), 9.0, np.float32)  # stale junk
    data["c0"] = np.full((2, 2 * n, 64), 9.0, np.float32)
    refresh_states(policy, data, n)
    with torch.no_grad():
        _, _, (h, c) = policy({k: v[:, :n] for k, v in obs.items()}, torch.zeros(T2, n, 8),
                              torch.as_tensor(data["starts"][:, :n]), policy.initial_state(n))
    np.testing.assert_allclose(data["h0"][:, n:], h.numpy(), atol=1e-6)
    np.testing.assert_allclose(data["c0"][:, n:], c.numpy(), atol=1e-6)
    assert np.all(data["h0"][:, :n] == 0.0)


def test_int8_checkpoint_is_small_and_close(policy, tmp_path):
    save_skill(tmp_path / "q.pt", skill_payload(policy, "pick", {}, 0, "x", weights="int8"))
    save_skill(tmp_path / "f.pt", skill_payload(policy, "pick", {}, 0, "x"))
    assert (tmp_path / "q.pt").stat().st_size < 0.4 * (tmp_path / "f.pt").stat().st_size
    quant, _ = load_skill_policy(tmp_path / "q.pt")
    obs = _obs(T, B)
    args = (torch.zeros(T, B, 8), torch.zeros(T, B, dtype=torch.bool))
    with torch.no_grad():
        a, _, _ = policy(obs, *args, policy.initial_state(B))
        b, _, _ = quant(obs, *args, quant.initial_state(B))
    assert (a - b).abs().max() < 0.05 * a.abs().max() + 1e-3
    with pytest.raises(ValueError, match="weights='int4'"):
        skill_payload(policy, "pick", {}, 0, "x", weights="int4")


def test_fine_sensor_input_resolves_centimetres_and_round_trips(tmp_path):
    torch.manual_seed(0)
    fine = build_policy("pick", hidden_size=32, base_planes=8, fine_scale=10.0).eval()
    feats = fine.features
    obs = {k: v[0] for k, v in _obs(1, 2).items()}
    moved = {**obs, "sensors": obs["sensors"].clone()}
    moved["sensors"][:, 11] += 0.02  # 2 cm more apple offset along x
    assert feats.sensor_mlp[0].in_features == 24 + 4 + 13  # raw, option, magnified copy
    with torch.no_grad():
        w = feats.sensor_mlp[0].weight
        w[:, :28] = 0.0  # only the magnified copy reaches the features now
        assert not torch.allclose(feats(obs), feats(moved))
    path = tmp_path / "fine.pt"
    save_skill(path, skill_payload(fine, "pick", {}, 0, "test"))
    loaded, _ = load_skill_policy(path)
    assert loaded.kwargs["fine_scale"] == 10.0
    x = _obs(T, B)
    args = (torch.zeros(T, B, 8), torch.zeros(T, B, dtype=torch.bool), loaded.initial_state(B))
    with torch.no_grad():
        assert torch.allclose(fine(x, *args)[0], loaded(x, *args)[0], atol=1e-6)


def test_navigate_stop_gates_stop_still_where_their_rule_holds():
    """A gate's slots stop with the base still; the others get the network's own action,
    the same as with no gate."""
    from when2ask_manip.skills.learned import SkillStepper
    from when2ask_manip.skills.navigate import NAV_MAX_DISTANCE

    torch.manual_seed(1)
    nav = build_policy("navigate", hidden_size=32).eval()
    torch.nn.init.normal_(nav.actor.weight, std=0.5)
    torch.nn.init.constant_(nav.actor.bias, -3.0)  # the network itself never says stop
    options = [Option.NAVIGATE_TABLE, Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK,
               Option.NAVIGATE_TABLE]
    sensors = np.zeros((4, 24), np.float32)
    sensors[:, 17:21] = 5.0, 0.0, 5.0, 0.0  # both targets far
    sensors[0, 17] = NAV_MAX_DISTANCE[Option.NAVIGATE_TABLE] - 0.1  # 0: at the apple on the table
    sensors[1, [10, 17]] = 1.0, 0.4  # 1: the apple in hand
    sensors[2, 19] = 0.3  # 2: at the basin, navigating to the sink, holding nothing
    sensors[3, 19] = 0.3  # 3: at the basin, but it navigates to the table
    depth = np.random.default_rng(0).random((4, 64, 64, 1)).astype(np.float32)
    acts = {gate: SkillStepper(nav, "navigate", 4, nav_stop_gate=gate).act(
        [0, 1, 2, 3], depth, sensors, options) for gate in ("none", "in_hand", "halt", "sensed")}
    plain = acts["none"]
    assert (plain[:, 3] < 0).all() and np.abs(plain[:, :3]).max() > 0.01  # moving, no stop
    stopped = [0.0, 0.0, 0.0, 1.0]
    # "halt": the base is commanded to move in slots 0 and 2, so only the in-hand slot stops.
    for gate, gated in (("in_hand", [1]), ("halt", [1]), ("sensed", [0, 1, 2])):
        for k in range(4):
            if k in gated:
                np.testing.assert_array_equal(acts[gate][k], stopped, err_msg=f"{gate} {k}")
            else:
                np.testing.assert_allclose(acts[gate][k], plain[k], err_msg=f"{gate} {k}")
    assert SkillStepper(nav, "navigate", 1).nav_stop_gate == "halt"  # the default
    pick = SkillStepper(build_policy("pick", hidden_size=32).eval(), "pick", 1)
    assert pick.nav_stop_gate == "none"  # the gate is Navigate's alone
    with pytest.raises(ValueError, match="nav_stop_gate='always'"):
        SkillStepper(nav, "navigate", 1, nav_stop_gate="always")


def test_pick_grip_gates_close_the_grip_where_their_rule_holds():
    """A gate's slots get "close" as their grip output; the rest of their action, and every
    other slot, is the network's own, the same as with no gate."""
    from when2ask_manip.skills.learned import SkillStepper
    from when2ask_manip.skills.skill_env import PICK_GRIP_DIM

    torch.manual_seed(2)
    pick = build_policy("pick", hidden_size=32).eval()
    torch.nn.init.normal_(pick.actor.weight, std=0.5)
    torch.nn.init.constant_(pick.actor.bias, 0.0)
    pick.actor.bias.data[PICK_GRIP_DIM] = -3.0  # the network itself always opens
    sensors = np.zeros((3, 24), np.float32)
    sensors[:, 11:14] = 0.0, 0.0, -0.2  # the apple 20 cm below the grip site
    sensors[1, 10] = 1.0  # 1: holding it
    sensors[2, 11:14] = 0.01, 0.0, -0.02  # 2: the apple within the grasp radius, not held
    depth = np.random.default_rng(0).random((3, 64, 64, 1)).astype(np.float32)
    options = [Option.PICK] * 3
    acts = {gate: SkillStepper(pick, "pick", 3, pick_grip_gate=gate).act(
        [0, 1, 2], depth, sensors, options) for gate in ("none", "hold", "auto")}
    plain = acts["none"]
    assert (plain[:, PICK_GRIP_DIM] < 0).all()
    arm = [i for i in range(8) if i != PICK_GRIP_DIM]
    for gate, closed in (("hold", [1]), ("auto", [1, 2])):
        for k in range(3):
            if k in closed:
                assert acts[gate][k, PICK_GRIP_DIM] == 1.0, (gate, k)
                np.testing.assert_allclose(acts[gate][k, arm], plain[k, arm])
            else:
                np.testing.assert_allclose(acts[gate][k], plain[k], err_msg=f"{gate} {k}")
    assert SkillStepper(pick, "pick", 1).pick_grip_gate == "auto"  # the default
    nav = SkillStepper(build_policy("navigate", hidden_size=32), "navigate", 1)
    assert nav.pick_grip_gate == "none"  # the gate is Pick's alone
    with pytest.raises(ValueError, match="pick_grip_gate='always'"):
        SkillStepper(pick, "pick", 1, pick_grip_gate="always")
