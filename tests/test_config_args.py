"""Config dataclasses -> flags: types, docs as help, aliases, and the generated planner flags."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import pytest

from when2ask_manip.cli import build_parser
from when2ask_manip.config_args import (
    _field_docs,
    add_config_args,
    check_fields,
    config_flags,
    config_from_args,
    config_from_dict,
    setting,
)
from when2ask_manip.planner import PlannerConfig


@dataclass(frozen=True)
class Example:
    """A config."""

    rate: float = 0.5  # a share, 50 % by default
    # the leading comment of a field without one on its line
    name: str | None = None
    count: int = 3  # how many, with a doc that
    # goes on below its line
    loud: bool = True  # say so


def parse(argv, **kwargs):
    p = argparse.ArgumentParser()
    add_config_args(p, Example, **kwargs)
    return config_from_args(Example, p.parse_args(argv)), p


@pytest.mark.parametrize("config", [Example(), Example(rate=0.25, name="a b", loud=False),
                                    Example(count=0, loud=True)])
def test_config_flags_parse_back_to_the_config(config):
    import shlex
    from dataclasses import asdict

    flags = config_flags(Example, asdict(config), skip=())
    assert parse(shlex.split(" ".join(flags)))[0] == config
    skipped = config_flags(Example, {**asdict(config), "count": 9}, skip=("count",))
    assert skipped == [f for f in flags if not f.startswith("--count")]


def test_fields_become_typed_flags_with_their_docs():
    cfg, p = parse(["--rate", "0.25", "--name", "x", "--count", "7", "--no-loud"])
    assert cfg == Example(rate=0.25, name="x", count=7, loud=False)
    assert parse(["--name", "none"])[0].name is None
    docs = _field_docs(Example)
    assert docs["name"] == "the leading comment of a field without one on its line"
    assert docs["count"] == "how many, with a doc that goes on below its line"
    assert "50 % by default" in p.format_help()  # a % in a doc is not a format directive
    with pytest.raises(SystemExit):
        parse(["--count", "many"])


@dataclass(frozen=True)
class Extended(Example):
    """A config with its base's fields and one of its own."""

    depth: int = 2  # its own field


def test_an_inherited_field_keeps_its_docs_and_its_flag():
    docs = _field_docs(Extended)
    assert docs["count"] == "how many, with a doc that goes on below its line"
    assert docs["depth"] == "its own field"
    p = argparse.ArgumentParser()
    add_config_args(p, Extended)
    assert config_from_args(Extended, p.parse_args(["--count", "4", "--depth", "5"])) == \
        Extended(count=4, depth=5)


def test_the_asking_protocol_is_declared_once_for_every_task():
    """Pick&Place's mediator config inherits eq. 1's penalty, the frames, the option status,
    asks at termination, the facts as input and the decision rule's settings from the
    task-independent one
    instead of declaring them again."""
    from when2ask_manip.mediator.protocol import TaskMediatorConfig
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig

    shared = set(TaskMediatorConfig.__annotations__)
    assert shared == {"penalty", "ask_cost", "frames", "option_status", "ask_on_termination",
                      "keep_unless_changed", "decide_every", "fact_input", "mark_forced"}
    assert issubclass(MediatorConfig, TaskMediatorConfig)
    assert not shared & set(MediatorConfig.__annotations__)


def test_aliases_choices_and_a_subset():
    cfg, _ = parse(["--quiet", "--n", "2"], aliases={"--quiet": ("loud", False), "--n": "count"})
    assert cfg.loud is False and cfg.count == 2
    with pytest.raises(SystemExit):
        parse(["--count", "4"], choices={"count": (1, 2, 3)})
    cfg, p = parse([], only=("rate",))
    assert cfg == Example() and "--count" not in p.format_help()


def test_every_planner_field_is_a_flag_of_plan_and_the_old_spellings_still_work():
    sub = next(a for a in build_parser("plan")._actions
               if isinstance(a, argparse._SubParsersAction))
    plan = sub.choices["plan"]
    text = plan.format_help()
    from dataclasses import fields
    for f in fields(PlannerConfig):
        assert "--" + f.name.replace("_", "-") in text, f.name
    args = plan.parse_args(["--facts", "[]", "--untuned", "--lenient", "--cache", "c.json",
                            "--timeout", "3"])
    cfg = config_from_args(PlannerConfig, args)
    assert (cfg.tuned, cfg.read_facts, cfg.cache_path, cfg.timeout_s) == (False, "free", "c.json",
                                                                          3.0)


@dataclass(frozen=True)
class Inner:
    """A nested config."""

    size: int = 4  # its size
    rate: float = 0.1  # a name the outer config has too


@dataclass(frozen=True)
class Outer:
    """A config holding another."""

    rate: float = 0.5  # the outer rate
    inner: Inner = Inner(size=8)  # the inner one


def parse_outer(argv):
    p = argparse.ArgumentParser()
    add_config_args(p, Outer)
    return config_from_args(Outer, p.parse_args(argv)), p


def test_a_nested_config_gets_dotted_flags_and_its_flat_spelling_where_free():
    assert parse_outer([])[0] == Outer()  # the outer default of the inner config, not Inner()
    assert parse_outer(["--inner.size", "3"])[0].inner == Inner(size=3)
    assert parse_outer(["--size", "3"])[0].inner == Inner(size=3)  # today's flat spelling
    # A name the outer config has keeps its outer meaning; the inner one is only dotted.
    config = parse_outer(["--rate", "0.2", "--inner.rate", "0.3"])[0]
    assert (config.rate, config.inner.rate) == (0.2, 0.3)
    assert "the inner one" not in parse_outer([])[1].format_help()  # flags, not the holder
    assert "its size (default: 8)" in parse_outer([])[1].format_help()


def test_nested_config_flags_round_trip_and_old_flat_dicts_still_read():
    from dataclasses import asdict

    from when2ask_manip.config_args import config_from_dict, nest_config

    config = Outer(rate=0.25, inner=Inner(size=2, rate=0.7))
    flags = config_flags(Outer, asdict(config))
    assert flags == ["--rate 0.25", "--inner.size 2", "--inner.rate 0.7"]
    assert parse_outer(" ".join(flags).split())[0] == config
    # A dict written before `inner` was nested: its fields move in; the outer ones stay.
    flat = {"rate": 0.25, "size": 2}
    assert nest_config(Outer, flat) == {"rate": 0.25, "inner": {"size": 2}}
    assert config_from_dict(Outer, flat) == Outer(rate=0.25, inner=Inner(size=2))
    assert config_from_dict(Outer, asdict(config)) == config


def test_train_mediator_reads_an_engine_from_its_dotted_and_its_old_flags():
    from when2ask_manip.engine import EngineConfig
    from when2ask_manip.mediator.tasks.pickplace.train import TrainMediatorConfig

    parser = build_parser()
    for argv in (["--engine.num-envs", "4", "--engine.workers", "0"],
                 ["--num-envs", "4", "--workers", "0"]):
        args = parser.parse_args(["train-mediator", *argv])
        config = config_from_args(TrainMediatorConfig, args)
        assert config.engine == EngineConfig(num_envs=4, workers=0)
    with pytest.raises(ValueError, match="num_envs=0 is not allowed"):
        config_from_args(TrainMediatorConfig, parser.parse_args(["train-mediator",
                                                                  "--num-envs", "0"]))


@dataclass(frozen=True)
class Checked:
    """A config whose fields say what they may be."""

    count: int = setting(2, low=1)  # at least one
    share: float = setting(0.5, low=0, high=1)  # a share
    rate: float = setting(2.0, above=0)  # a rate, not 0
    kind: str = setting("a", choices=("a", "b"))  # one of two
    limit: int | None = None  # none, or an int
    sizes: tuple[int, ...] = (1, 2)  # not a scalar: only its annotation's origin is checked
    inner: Inner = Inner()  # a nested config

    def __post_init__(self) -> None:
        check_fields(self)


@pytest.mark.parametrize("kwargs, message", [
    ({"count": 0}, "count=0 is not allowed; it must be an int >= 1"),
    ({"count": True}, "count=True is not allowed; it must be an int"),
    ({"count": 1.5}, "count=1.5 is not allowed; it must be an int"),
    ({"share": 1.5}, "share=1.5 is not allowed; it must be a number in [0, 1]"),
    ({"share": float("nan")}, "share=nan is not allowed; it must be a number in [0, 1]"),
    ({"rate": 0.0}, "rate=0.0 is not allowed; it must be a number > 0"),
    ({"rate": float("inf")}, "rate=inf is not allowed; it must be a number > 0"),
    ({"kind": "c"}, "kind='c' is not allowed; use one of ('a', 'b')"),
    ({"limit": "x"}, "limit='x' is not allowed; it must be an int"),
    ({"inner": 3}, "inner=3 is not allowed; it must be of type Inner"),
])
def test_check_fields_names_the_field_the_value_and_what_is_allowed(kwargs, message):
    with pytest.raises(ValueError) as err:
        Checked(**kwargs)
    assert str(err.value) == message
    assert Checked(count=1, share=1, limit=None) == Checked(count=1, share=1.0)  # ints are numbers


def test_bounded_flags_refuse_what_the_config_refuses(capsys):
    p = argparse.ArgumentParser()
    add_config_args(p, Checked, exclude=("inner.size", "inner.rate"), check_bounds=True)
    assert p.parse_args(["--rate", "0.5", "--count", "3"]).rate == 0.5
    for argv, message in ((["--rate", "0"], "--rate: 0.0 is not allowed; it must be a number > 0"),
                          (["--count", "0"], "--count: 0 is not a positive int"),
                          (["--share", "nan"], "--share: nan is not allowed")):
        with pytest.raises(SystemExit):
            p.parse_args(argv)
        assert message in capsys.readouterr().err


def test_a_settings_choices_become_its_flags_choices(capsys):
    p = argparse.ArgumentParser()
    add_config_args(p, Checked, exclude=("inner.size", "inner.rate"))
    assert p.parse_args(["--kind", "b"]).kind == "b"
    with pytest.raises(SystemExit):
        p.parse_args(["--kind", "c"])
    assert "invalid choice: 'c'" in capsys.readouterr().err


SHIPPED_COMMANDS = ("never_policy_learned", "when2ask_asking_policy_learned",
                    "when2ask_asking_policy_learned_gated",
                    "when2ask_asking_policy_learned_network", "skill_navigate", "skill_pick",
                    "skill_place", "skill_navigate_habitat", "skill_place_habitat")


@pytest.mark.parametrize("name", SHIPPED_COMMANDS)
def test_a_shipped_checkpoints_training_command_still_parses(name):
    """The commands the shipped JSONs record use the flat spellings of before the configs
    were nested; they still give a valid run config. (The two scripted asking policies'
    commands predate the engine: their --n-envs was never a train-mediator flag.)"""
    import json
    import shlex
    from dataclasses import asdict

    from when2ask_manip.mediator.tasks.pickplace.train import DERIVED as MEDIATOR_DERIVED
    from when2ask_manip.mediator.tasks.pickplace.train import TrainMediatorConfig
    from when2ask_manip.paths import assets_dir
    from when2ask_manip.skills.train import DERIVED as SKILL_DERIVED
    from when2ask_manip.skills.train import TrainSkillConfig

    command = json.loads((assets_dir() / "checkpoints" / f"{name}.json").read_text())[
        "training_command"]
    argv = shlex.split(command)
    argv = argv[2:] if argv[0] == "python" else argv[1:]
    command_name = "train-skill" if name.startswith("skill_") else "train-mediator"
    if argv[0] != command_name:
        argv = [command_name, *argv]
    args = build_parser().parse_args(argv)
    args.init_from = ""  # the run's source checkpoint need not be on this machine
    cls = TrainSkillConfig if command_name == "train-skill" else TrainMediatorConfig
    config = config_from_args(cls, args)
    # Written back in today's (dotted) spelling, the command gives the same config again.
    derived = (SKILL_DERIVED if cls is TrainSkillConfig else MEDIATOR_DERIVED)
    again = shlex.split(" ".join(config_flags(cls, asdict(config), skip=derived)))
    assert config_from_args(cls, build_parser().parse_args([command_name, *again])) == config
    stated = {a.lstrip("-").replace("-", "_") for a in argv if a.startswith("--")}
    if "depth_size" in stated:  # a flat spelling that now sets a nested config's field
        nested = config.mediator if cls is TrainMediatorConfig else config.env
        assert nested.depth_size == int(argv[argv.index("--depth-size") + 1])


@dataclass(frozen=True)
class Listed:
    """A config with list settings."""

    rooms: tuple[str, ...] = setting(("a", "b"), choices=("a", "b", "c"))  # some rooms
    seeds: tuple[int, ...] = setting((0, 1), low=0)  # training seeds

    def __post_init__(self) -> None:
        check_fields(self)


def test_a_list_setting_is_one_comma_separated_flag_with_its_items_checked(capsys):
    p = argparse.ArgumentParser()
    add_config_args(p, Listed, check_bounds=True)
    assert config_from_args(Listed, p.parse_args([])) == Listed()
    parsed = config_from_args(Listed, p.parse_args(["--rooms", "c,a", "--seeds", "3, 5"]))
    assert parsed == Listed(rooms=("c", "a"), seeds=(3, 5))
    for argv, message in ((["--rooms", "a,bogus"], "--rooms: bogus not allowed; give some of"),
                          (["--seeds", "1,-2"], "--seeds: -2 not allowed; give items >= 0")):
        with pytest.raises(SystemExit):
            p.parse_args(argv)
        assert message in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"rooms=\('d',\) is not allowed \(\['d'\]\)"):
        Listed(rooms=("d",))


def test_config_flags_read_a_json_tuple_as_its_default_or_as_comma_items():
    """A tuple setting comes back from run_config.json as a list: the default gives no flag,
    anything else the comma-separated flag that parses back to it."""
    import json
    from dataclasses import asdict

    from when2ask_manip.mediator.tasks.pickplace.train import TrainMediatorConfig

    as_json = json.loads(json.dumps(asdict(TrainMediatorConfig())))
    assert not [f for f in config_flags(TrainMediatorConfig, as_json) if "replay" in f]
    as_json["mediator"]["replay_seeds"] = [222, 236]
    assert "--mediator.replay-seeds 222,236" in config_flags(TrainMediatorConfig, as_json)
    assert config_from_dict(TrainMediatorConfig, as_json).mediator.replay_seeds == (222, 236)
