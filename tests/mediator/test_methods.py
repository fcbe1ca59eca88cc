"""The method registry and users' own policies: module:factory (the docs' example, run
end to end through evaluate) and SB3 .zip files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from when2ask_manip.cli import build_parser, main
from when2ask_manip.mediator.baselines import HardCodedMediator
from when2ask_manip.mediator.checkpoint import SB3Mediator
from when2ask_manip.mediator.methods import LEARNED, METHODS, make_policy, user_policy
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, observation_space
from when2ask_manip.mediator.tasks.pickplace.shipped import shipped_policy

ROOT = Path(__file__).resolve().parents[2]


def docs_example() -> str:
    text = (ROOT / "docs" / "policies.md").read_text()
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_every_method_builds_and_the_learned_ones_ship():
    for method in METHODS:
        policy = make_policy(method, 3, shipped_policy(method) if method in LEARNED else None)
        assert policy.name == method
    with pytest.raises(ValueError, match="needs a checkpoint"):
        make_policy("when2ask")  # the generic registry knows no task's shipped files
    for method in LEARNED:
        for actor in ("scripted", "learned"):
            path = shipped_policy(method, actor)
            assert path.is_file() and path.with_suffix(".json").is_file()
    # The learned actor's policies are their own, trained with the learned skills.
    for method in LEARNED:
        learned = json.loads(shipped_policy(method, "learned").with_suffix(".json").read_text())
        assert learned["actor"] == "learned" and shipped_policy(method, "learned") != \
            shipped_policy(method, "scripted")
    # A regime with its own learned-actor policy ships it, trained in that regime.
    for rules in ("network", "gated", "habitat"):
        own = shipped_policy("when2ask", "learned", rules)
        assert own.is_file() and own != shipped_policy("when2ask", "learned")
        assert json.loads(own.with_suffix(".json").read_text())["skill_rules"] == rules
    assert shipped_policy("when2ask", "learned", "network") != \
        shipped_policy("when2ask", "learned", "gated")
    assert shipped_policy("never", "learned", "network") == shipped_policy("never", "learned")
    assert shipped_policy("when2ask", "scripted", "network") == shipped_policy("when2ask")
    assert shipped_policy("when2ask", "learned", "habitat") != \
        shipped_policy("when2ask", "learned", "network")
    with pytest.raises(ValueError, match="skill_rules='paper' is not allowed"):
        shipped_policy("when2ask", "learned", "paper")
    with pytest.raises(ValueError, match="actor='oracle' is not allowed"):
        shipped_policy("when2ask", "oracle")
    with pytest.raises(ValueError, match="'oracle' is not allowed"):
        make_policy("oracle")
    with pytest.raises(ValueError, match="has no checkpoint"):
        shipped_policy("always")
    with pytest.raises(ValueError, match="does not exist"):
        make_policy("when2ask", checkpoint="/nonexistent/policy.pt")


def test_the_docs_example_runs_through_evaluate(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_policy_for_test.py").write_text(docs_example())
    out = tmp_path / "mine.json"
    assert main(["evaluate", "--policy", "my_policy_for_test:make", "--episodes", "2",
                 "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["method"] == "ask-every-25" and report["policy"] == "my_policy_for_test:make"
    assert len(report["episodes"]) == 2
    for ep in report["episodes"]:
        # Each option it ran began with an ask, and an option still running after its 25th,
        # 50th, ... step was asked about again there.
        options = ep["options"]
        again = sum((t["steps"] - 1) // 25 for t in options if t["steps"] > 0)
        assert ep["interactions"] >= len(options) + again
        assert again > 0  # the policy did more than Hard-coded would (options run > 25 steps)


def test_bad_policy_specs_are_one_clear_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "not_a_policy.py").write_text("def make():\n    return 42\n")
    cases = [("no_colon", "give package.module:factory"),
             ("no_such_module_xyz:make", "cannot import 'no_such_module_xyz'"),
             ("not_a_policy:missing", "has no callable 'missing'"),
             ("not_a_policy:make", "returned int, not an AskingPolicy"),
             (str(tmp_path / "absent.zip"), "no such file")]
    for spec, message in cases:
        with pytest.raises(ValueError, match=re.escape(message)):
            user_policy(spec)
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="not a stable-baselines3 PPO file"):
        user_policy(str(junk))


class _SpacesOnly(gym.Env):
    """The mediator's spaces, to build and save an untrained SB3 model (never stepped)."""

    def __init__(self, action_n: int = 2) -> None:
        self.observation_space = observation_space(MediatorConfig(depth_size=32))
        self.action_space = gym.spaces.Discrete(action_n)

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}


def test_an_sb3_zip_is_an_asking_policy(tmp_path):
    from stable_baselines3 import PPO

    from when2ask_manip.mediator.policy import AskingFeatures

    model = PPO("MultiInputPolicy", _SpacesOnly(), n_steps=8, batch_size=8, device="cpu",
                policy_kwargs={"features_extractor_class": AskingFeatures})
    path = tmp_path / "mine.zip"
    model.save(path)
    policy = user_policy(str(path), deterministic=True)
    assert isinstance(policy, SB3Mediator) and policy.name == "sb3:mine"
    assert policy.meta["observation_shapes"]["depth"] == [5, 32, 32]
    obs = {k: np.stack([v, v]) for k, v in model.observation_space.sample().items()}
    want = [int(a) for a in model.predict(obs, deterministic=True)[0]]
    assert policy.act_batch(obs, [{}, {}], [0, 1]) == want
    PPO("MultiInputPolicy", _SpacesOnly(action_n=4), device="cpu").save(tmp_path / "opt.zip")
    with pytest.raises(ValueError, match="takes Discrete\\(2\\)"):
        user_policy(str(tmp_path / "opt.zip"))
    assert HardCodedMediator().name == "hardcoded"


def test_every_rule_baseline_reaches_every_consumer_from_its_one_registry_line():
    """A new baseline is its class and one line in baselines.RULES: the method registry, the
    CLI, the demo, the best-of row and the MiniGrid table all read their methods from it."""
    from when2ask_manip.mediator.baselines import RULES, AskingPolicy
    from when2ask_manip.mediator.methods import BASELINES, METHODS, make_policy
    from when2ask_manip.mediator.results_table import BEST_OF_METHODS
    from when2ask_manip.mediator.tasks.minigrid.table import METHOD_ORDER
    from when2ask_manip.mediator.tasks.pickplace.demo import DemoConfig

    assert BASELINES == tuple(RULES) == BEST_OF_METHODS == METHOD_ORDER[:len(RULES)]
    assert METHODS == (*RULES, "never", "when2ask") and DemoConfig().methods == METHODS
    parser = build_parser()
    for name, factory in RULES.items():
        assert parser.parse_args(["evaluate", "--method", name]).method == name
        policy = make_policy(name, seed=3)
        assert isinstance(policy, AskingPolicy) and policy.name == name
        assert type(factory(3)) is type(policy)


def test_the_onchange_in_pick_probe_loads_as_a_user_policy_and_asks_only_inside_pick(
        monkeypatch):
    from pathlib import Path

    from when2ask_manip.mediator.baselines import ASK, NOT_ASK
    from when2ask_manip.mediator.methods import user_policy

    monkeypatch.chdir(Path(__file__).parents[2] / "scripts")
    probe = user_policy("rule_probes:onchange_in_pick")
    probe.reset(0)

    def act(facts, option, done=False):
        return probe.act({}, {"facts": facts, "option": option, "option_done": done})

    assert act(["a"], None) == ASK  # no option yet
    assert act(["b"], "Navigate(table)") == NOT_ASK  # the facts changed outside Pick
    assert act(["b"], "Navigate(table)", done=True) == ASK  # its termination test passed
    assert act(["b"], "Pick(apple)") == NOT_ASK  # the same facts as at the last ask
    assert act(["b", "robot is holding the apple"], "Pick(apple)") == ASK
    assert act(["c"], "Navigate(sink)") == NOT_ASK
