"""The when2ask-manip CLI: the demo job end to end, and bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys

import imageio.v3 as iio
import pytest

from when2ask_manip.cli import main


def test_demo_compares_methods_and_writes_table_and_video(tmp_path, capsys):
    out = tmp_path / "demo"
    argv = ["demo", "--episodes", "1", "--methods", "hardcoded,when2ask", "--actor", "scripted",
            "--out-dir", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| hardcoded |" in printed and "| when2ask |" in printed and "Stage3" in printed
    for method in ("hardcoded", "when2ask"):
        report = json.loads((out / f"{method}.json").read_text())
        assert len(report["episodes"]) == 1 and report["actor"] == "scripted"
        assert report["summary"]["interactions"]["mean"] == report["episodes"][0]["interactions"]
    assert (out / "table.csv").read_text().startswith(
        "method,episodes,skill_rules,stage1,stage1_ci95_low")
    summary = json.loads((out / "results.json").read_text())
    frames = iio.imread(summary["video"]["path"], index=None)
    assert frames.shape[-1] == 3 and frames.shape[2] == 2 * 640  # two episodes side by side
    steps = max(json.loads((out / f"{m}.json").read_text())["episodes"][0]["steps"]
                for m in ("hardcoded", "when2ask"))
    assert frames.shape[0] >= steps // 2 + 10  # every 2nd env step, then 1 s of the end state
    labels = summary["video"]["ask_labels"]  # one per ask of each side, as overlaid
    for method in ("hardcoded", "when2ask"):
        assert len(labels[method]) == json.loads(
            (out / f"{method}.json").read_text())["episodes"][0]["interactions"]
    assert summary["planner_warmup_s"] > 0 and "planner warm-up" in printed
    for name in ("results.png", "training_curves.png"):  # this run's plot, the shipped training
        assert (out / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_demo_defaults_to_the_learned_skills_and_their_asking_policy(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--episodes", "1", "--methods", "hardcoded,when2ask", "--out-dir",
                 str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| hardcoded |" in printed and "| when2ask |" in printed
    report = json.loads((out / "when2ask.json").read_text())
    assert report["actor"] == "learned" and len(report["episodes"]) == 1
    from when2ask_manip.mediator.tasks.pickplace.shipped import (
        EXPERIMENT_SKILL_RULE,
        shipped_policy,
    )

    shipped = shipped_policy("when2ask", "learned", EXPERIMENT_SKILL_RULE)
    assert report["checkpoint"].endswith(shipped.name)
    assert report["skill_rules"] == EXPERIMENT_SKILL_RULE
    summary = json.loads((out / "results.json").read_text())
    assert summary["actor"] == "learned"
    assert iio.imread(summary["video"]["path"], index=None).shape[2] == 2 * 640


@pytest.mark.parametrize("argv", [
    ["demo"], ["evaluate"], ["eval-skill"], ["train-mediator"]])
def test_every_learned_actor_command_takes_the_skill_regime(argv, capsys):
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    assert "--skill-rules" in capsys.readouterr().out


@pytest.mark.parametrize("argv, expected", [
    (["demo"], "experiment"), (["evaluate"], "experiment"), (["eval-skill"], "skills")])
def test_mediator_commands_default_to_the_experiment_regime(argv, expected, capsys):
    from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE
    from when2ask_manip.skills.names import SKILL_RULE

    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    default = EXPERIMENT_SKILL_RULE if expected == "experiment" else SKILL_RULE
    assert f"default: {default}" in " ".join(capsys.readouterr().out.split())


def test_train_mediator_defaults_to_the_experiment_regime():
    from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE
    from when2ask_manip.mediator.tasks.pickplace.train import TrainMediatorConfig

    assert TrainMediatorConfig().skill_rules == EXPERIMENT_SKILL_RULE


@pytest.mark.parametrize("script", ["eval_chain.py", "render_handoff.py", "handoff_matrix.py"])
def test_every_learned_actor_script_takes_the_skill_regime(script):
    from pathlib import Path

    path = Path(__file__).parents[1] / "scripts" / script
    proc = subprocess.run([sys.executable, str(path), "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "--skill-rules" in proc.stdout


def test_skill_regimes_name_their_gates_and_refuse_others():
    from when2ask_manip.skills.names import regime_label, skill_rule_definitions, skill_rule_gates

    assert skill_rule_gates("gated") == ("halt", "auto")
    assert skill_rule_gates("network") == ("none", "none")
    assert skill_rule_gates("habitat") == ("none", "none")
    assert [skill_rule_definitions(r) for r in ("gated", "network", "habitat")] == [
        "benchmark", "benchmark", "habitat"]
    assert regime_label("learned", "habitat") == "habitat"
    assert regime_label("scripted", "network") == "scripted"
    assert regime_label("scripted", "habitat") == "scripted (habitat)"
    with pytest.raises(ValueError, match="skill_rules='paper'.*gated"):
        skill_rule_gates("paper")
    with pytest.raises(ValueError, match="skill_rules='paper'.*gated"):
        skill_rule_definitions("paper")


def test_a_regime_whose_learned_skills_are_missing_names_the_files(monkeypatch, tmp_path):
    from when2ask_manip.skills import actor

    monkeypatch.setattr(actor, "assets_dir", lambda: tmp_path)
    assert actor.shipped_skill_checkpoint("pick", "habitat").name == "skill_pick_habitat.pt"
    with pytest.raises(FileNotFoundError, match="skill_navigate_habitat.pt.*--env.definitions "
                                                "habitat"):
        actor.load_learned_policies(definitions="habitat")
    with pytest.raises(ValueError, match="definitions='paper' is not allowed"):
        actor.shipped_skill_checkpoint("pick", "paper")


@pytest.mark.parametrize("argv, message", [
    (["--actor", "scripted", "--episodes", "1"], "needs --actor learned"),
    (["--task", "minigrid-simple-door-key"], "Pick&Place only"),
])
def test_the_oracle_refuses_the_scripted_actor_and_minigrid(argv, message, capsys):
    assert main(["evaluate", "--method", "oracle", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["planner-eval", "--phrasings", "free"], "add --read-facts free"),
    (["planner-eval", "--phrasings", "loose"], "allowed are"),
    (["evaluate", "--method", "oracle", "--actor", "learned", "--translator-noise", "0.1"],
     "the oracle's lookahead runs the expert translator"),
    (["evaluate", "--method", "hardcoded", "--translator-phrasing", "free_caption"],
     "add --read-facts free"),
    (["evaluate", "--method", "oracle", "--actor", "learned", "--translator-phrasing", "free",
      "--read-facts", "free"], "the oracle's lookahead runs the expert translator"),
])
def test_free_form_and_noisy_translator_flags_refuse_what_they_cannot_run(argv, message,
                                                                         capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_translator_phrasing_help_names_every_set(capsys):
    from when2ask_manip.mediator.tasks.pickplace.translator import TRANSLATOR_PHRASINGS

    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    help_text = text.split("--translator-phrasing {", 1)[1][:400]
    assert all(name in help_text for name in TRANSLATOR_PHRASINGS)


def test_render_scene(tmp_path):
    out = tmp_path / "scene.png"
    assert main(["render-scene", "--width", "320", "--height", "240", "--out", str(out)]) == 0
    image = iio.imread(out)
    assert image.shape == (240, 320, 3) and image.std() > 5


def test_bad_arguments_exit_with_a_message():
    proc = subprocess.run([sys.executable, "-m", "when2ask_manip.cli", "demo", "--episodes", "0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "not a positive int" in proc.stderr


@pytest.mark.parametrize("argv", [["nope"], ["demo", "--episodes", "x"]])
def test_argparse_rejects(argv):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2


@pytest.mark.parametrize("argv, message", [
    (["evaluate", "--method", "hardcoded", "--seed", "-1"], "argument --seed: -1 is not allowed"),
    (["render-scene", "--seed", "-7"], "argument --seed: -7 is not allowed"),
    (["render-scene", "--out", "noext"], "noext has suffix '(none)'; allowed: .png"),
    (["eval-skill", "--skill", "place", "--out", "."], "is a directory"),
    (["table", "x.json", "--csv", "t.txt"], "allowed: .csv"),
    (["plan", "--threads", "-2"], "argument --threads: -2 is not a positive int"),
    (["evaluate", "--method", "hardcoded", "--torch-threads", "0"], "--torch-threads: 0"),
    (["evaluate", "--method", "onchange", "--skill-rules", "paper"], "invalid choice"),
    (["evaluate", "--method", "hardcoded", "--translator-noise", "1.5"],
     "argument --translator-noise: 1.5 is not allowed; it must be a number in [0, 1]"),
    (["evaluate", "--method", "hardcoded", "--translator-phrasing", "poetry"],
     "argument --translator-phrasing: invalid choice: 'poetry'"),
    (["evaluate", "--method", "hardcoded", "--episodes", "0"],
     "argument --episodes: 0 is not a positive int"),
])
def test_bad_values_and_output_paths_are_refused_before_any_work(argv, message, capsys):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2 and message in capsys.readouterr().err


def test_an_output_under_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    with pytest.raises(SystemExit):
        main(["eval-skill", "--skill", "place", "--out", str(tmp_path / "f" / "r.json")])
    assert "is a file, not a folder" in capsys.readouterr().err


def test_eval_skill_streams_each_episode_to_a_jsonl(tmp_path):
    out = tmp_path / "place.json"
    assert main(["eval-skill", "--skill", "place", "--scripted", "--episodes", "3",
                 "--num-envs", "2", "--workers", "0", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    lines = (tmp_path / "place.episodes.jsonl").read_text().splitlines()
    logged = sorted((json.loads(line) for line in lines), key=lambda r: r["seed"])
    assert logged == report["episodes"] and len(logged) == 3


@pytest.mark.parametrize("content, message", [
    (None, "is a directory"), ("[1]", "holds a JSON list"), ("{bad", "is not JSON"),
    ('{"method": "x"}', "missing ['episodes', 'summary']"),
    ('{"method": "x", "episodes": [], "summary": {}}', "missing ['summary.stage1_success'"),
])
def test_table_names_the_bad_file(tmp_path, capsys, content, message):
    path = tmp_path / "sub" if content is None else tmp_path / "r.json"
    if content is None:
        path.mkdir()
    else:
        path.write_text(content)
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and message in err[0], err


def test_evaluate_judges_learned_policies_by_their_most_likely_action_by_default():
    from when2ask_manip.cli.main import build_parser

    def parsed(*flags):
        return build_parser().parse_args(["evaluate", "--method", "when2ask", *flags])

    assert parsed().deterministic is True  # the authors' evaluation: the argmax
    assert parsed("--sampled").deterministic is False
    assert parsed("--no-deterministic").deterministic is False
    assert parsed("--sampled", "--deterministic").deterministic is True  # the last one wins


@pytest.mark.parametrize("argv", [["evaluate"], ["evaluate", "--method", "hardcoded",
                                                  "--policy", "pkg.mod:make"]])
def test_evaluate_needs_exactly_one_of_method_and_policy(argv, capsys):
    assert main(argv) == 2
    assert "give one of --method (a built-in method) and --policy" in capsys.readouterr().err


def test_evaluate_flags_are_its_config_fields():
    """Every EvaluateConfig field is a flag, parsed back into the same config."""
    from dataclasses import fields

    from when2ask_manip.cli.evaluate import EvaluateConfig
    from when2ask_manip.cli.main import build_parser
    from when2ask_manip.config_args import config_from_args

    args = build_parser().parse_args(["evaluate", "--method", "onchange", "--sampled",
                                      "--no-ask-on-termination", "--translator-noise", "0.2"])
    config = config_from_args(EvaluateConfig, args)
    assert all(hasattr(args, f.name) for f in fields(EvaluateConfig))
    assert (config.method, config.deterministic, config.ask_on_termination,
            config.translator_noise) == ("onchange", False, False, 0.2)
    assert build_parser().parse_args(["evaluate", "--method", "when2ask"]
                                     ).ask_on_termination is None  # the method decides
