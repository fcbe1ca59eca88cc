"""The `when2ask-manip demo` job: the paper's comparison on held-out episodes with the shipped
checkpoints — Table 2, learning curves and one hand-off video."""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass, replace
from pathlib import Path

from when2ask_manip.atomic import save_figure_atomic, write_json_atomic
from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.checkpoint import mediator_sizes
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.methods import ASK_ON_TERMINATION, LEARNED, METHODS, make_policy
from when2ask_manip.mediator.results_table import results_table
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.handoff_video import (
    replayed_pair,
    strip_replays,
    write_handoff_video,
)
from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE, shipped_policy
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
from when2ask_manip.mediator.trainer import plot_curves
from when2ask_manip.skills.actor import ACTORS
from when2ask_manip.skills.names import (
    SKILL_RULES,
    regime_label,
    skill_rule_definitions,
    skill_rule_gates,
)

VIDEO_METHODS = ("hardcoded", "when2ask")  # the hand-off video's left and right


@dataclass(frozen=True)
class DemoConfig:
    """Arguments of the demo job (the demo command's flags are generated from these)."""

    episodes: int = setting(10, low=1)  # held-out test episodes per method (the paper: 250)
    seed: int = setting(0, low=0)  # episode k uses reset seed seed + k on test spec k (mod 100)
    # <method>.json, table.md/csv, results.png, training_curves.png, handoff.mp4
    out_dir: Path = Path("results/demo")
    methods: tuple[str, ...] = METHODS  # which methods to compare (comma-separated)
    # skills: the shipped learned checkpoints (they fail inside options and at some
    # hand-offs) or the scripted experts (they hand over perfectly: a check of the machinery)
    actor: str = setting("learned", choices=ACTORS)
    # the learned skills' regime (SKILL_RULES; the default chosen by its headroom)
    skill_rules: str = setting(EXPERIMENT_SKILL_RULE, choices=tuple(SKILL_RULES))
    video: bool = True  # render one Hard-coded vs When2Ask hand-off video
    engine: EngineConfig = EngineConfig()  # the rollout engine (no more envs than episodes)

    def __post_init__(self) -> None:
        check_fields(self)
        bad = sorted(set(self.methods) - set(METHODS))
        if bad or not self.methods:
            raise ValueError(f"methods {bad or '[]'} not allowed; choose from {list(METHODS)}")

    def engine_for_episodes(self) -> EngineConfig:
        """The engine with no more envs than episodes."""
        return replace(self.engine, num_envs=min(self.engine.num_envs, self.episodes))


def run_demo(config: DemoConfig) -> dict:
    """Evaluates every method on the same seeded episodes; writes one JSON per method, the
    table (Markdown and CSV), the shipped asking policy's learning curves and a hand-off
    video (the first episode where Hard-coded fails after a hand-off and When2Ask gets
    further, else episode 0)."""
    from when2ask_manip.planner import Planner, PlannerConfig

    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    planner = Planner(PlannerConfig())
    # The first query pays the model's one-off warm-up (allocations, the prompt prefix's KV
    # cache): measured here and reported apart, so that "LLM s/episode" is the per-ask cost.
    warmup = planner.plan(["robot is not holding the apple"]).latency_s
    reports: dict[str, dict] = {}
    start = time.perf_counter()
    nav_gate, pick_gate = skill_rule_gates(config.skill_rules)
    rules = regime_label(config.actor, config.skill_rules)
    definitions = skill_rule_definitions(config.skill_rules)
    for method in config.methods:
        never = method == "never"
        policy = make_policy(method, config.seed, shipped_policy(
            method, config.actor, config.skill_rules) if method in LEARNED else None)
        sizes = mediator_sizes(policy.meta) if method in LEARNED else {}
        # The video's two methods keep every episode's actions: it replays this very run.
        replayed = tuple(range(config.seed, config.seed + config.episodes)) \
            if config.video and method in VIDEO_METHODS else ()
        env = VecMediatorEnv(None if never else planner.plan,
                             MediatorConfig(split="test", mode="options" if never else "ask",
                                            ask_on_termination=method in ASK_ON_TERMINATION,
                                            skill_definitions=definitions,
                                            replay_seeds=replayed, **sizes),
                             actor=config.actor, engine=config.engine_for_episodes(),
                             plan_many=None if never else planner.plan_many,
                             nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)
        try:
            report = evaluate(env, policy, config.episodes, config.seed)
        finally:
            env.close()
        report["actor"] = config.actor
        report["skill_rules"] = rules
        report["ask_on_termination"] = env.config.ask_on_termination
        reports[method] = report
        write_json_atomic(out / f"{method}.json",
                          {**report, "episodes": strip_replays(report["episodes"])})
    markdown, csv_text = results_table(list(reports.values()))
    (out / "table.md").write_text(markdown + "\n")
    (out / "table.csv").write_text(csv_text)
    results_png = out / "results.png"
    plot_results(reports, results_png)
    shipped = shipped_policy("when2ask", config.actor, config.skill_rules)
    meta = json.loads(shipped.with_suffix(".json").read_text())
    curves = None
    if meta.get("curves"):  # the shipped policy's own training, not this run's episodes
        curves = out / "training_curves.png"
        plot_curves(meta["curves"], curves, title=(
            f"training of the shipped asking policy ({meta.get('actor', '?')}, "
            f"{meta.get('steps', 0):,} steps): its curves, not this demo's episodes"))
    video = None
    if config.video and set(VIDEO_METHODS) <= set(reports):
        video = _handoff_video(out, reports, MediatorConfig(split="test"))
    summary = {"actor": config.actor, "skill_rules": rules, "episodes": config.episodes,
               "table": markdown,
               "wall_time_s": time.perf_counter() - start, "machine": platform.platform(),
               "planner_warmup_s": warmup, "results_plot": str(results_png),
               "curves": str(curves) if curves else None, "video": video}
    write_json_atomic(out / "results.json", summary)
    return summary


def plot_results(reports: dict[str, dict], path: Path) -> None:
    """This run's figures: each method's stage success with its 95 % interval, and its
    interactions per episode (log scale: Always asks at every step)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    methods = list(reports)
    x = np.arange(len(methods))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    for j, k in enumerate(("stage1", "stage2", "stage3")):
        stats = [reports[m]["summary"][f"{k}_success"] for m in methods]
        means = np.array([st["mean"] for st in stats])
        lo = means - np.array([st["ci95"][0] for st in stats])
        hi = np.array([st["ci95"][1] for st in stats]) - means
        ax1.bar(x + (j - 1) * 0.27, means, 0.27, yerr=[lo, hi], capsize=3, label=k.capitalize())
    n = len(reports[methods[0]]["episodes"])
    ax1.set(xticks=x, xticklabels=methods, ylim=(0, 1.05),
            ylabel=f"success ({n} test episodes, 95 % CI)")
    ax1.legend(fontsize=8)
    ax2.bar(x, [reports[m]["summary"]["interactions"]["mean"] for m in methods],
            color="tab:red")
    # symlog: linear near 0, so Never's 0 interactions is drawn as 0, log above (Always asks
    # at every step)
    ax2.set(xticks=x, xticklabels=methods, ylabel="interactions / episode")
    ax2.set_yscale("symlog", linthresh=1.0)
    ax2.set_ylim(bottom=0)
    fig.suptitle("this demo's evaluation episodes", fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path)


def _handoff_video(out: Path, reports: dict, config: MediatorConfig) -> dict:
    """Hard-coded and When2Ask side by side, replayed from this run's records."""
    h, w, failure = replayed_pair(reports["hardcoded"]["episodes"],
                                  reports["when2ask"]["episodes"])
    info = write_handoff_video(out / "handoff.mp4", h, w, config, (
        f"hardcoded ({h['end']})", reports["when2ask"]["method"]))
    return {"path": info["video"], "seed": h["seed"], "spec_index": h["spec_index"],
            "handoff_failure": failure, "hardcoded_end": h["end"],
            "replayed": True,  # from the table's own episodes (their recorded env actions)
            # what each ask did, as the video's overlay shows it (asks.ask_label)
            "ask_labels": {"hardcoded": info["left"]["ask_labels"],
                           "when2ask": info["right"]["ask_labels"]}}
