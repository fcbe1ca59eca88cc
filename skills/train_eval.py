"""Held-out test evaluations during skill training: test success against env steps."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from when2ask_manip.atomic import save_figure_atomic, write_json_atomic
from when2ask_manip.paths import git_sha
from when2ask_manip.skills.checkpoint import save_skill, skill_payload
from when2ask_manip.skills.evaluate import evaluate_skill


def test_due(cfg, run) -> bool:
    """A test evaluation is due before training starts and each time eval_every more env
    steps (DAgger's and PPO's) are done."""
    if not cfg.eval_every:
        return False
    return run.tested_at < 0 or run.steps // cfg.eval_every > run.tested_at // cfg.eval_every


def test_now(cfg, run, log: Callable[[dict], None], phase: str = "") -> None:
    """Evaluates the current policy on the held-out test episodes and logs it ("test" entry,
    curve in test_curve.json / .png). Checkpointed first, so that a run killed during the
    evaluation resumes with the same policy and evaluates it again."""
    run.save()
    phase = phase or run.phase
    snap = run.out / "tests" / f"{phase}_{run.steps:08d}.pt"
    snap.parent.mkdir(exist_ok=True)
    save_skill(snap, skill_payload(run.policy, cfg.skill, asdict(cfg), run.steps, git_sha(),
                                   weights="fp16", extra={"phase": phase}))
    res = evaluate_skill(cfg.skill, snap, cfg.eval_episodes, seed=0, split="test",
                         depth_size=cfg.depth_size, num_envs=min(8, cfg.eval_episodes),
                         workers=cfg.engine.workers)
    run.tested_at = run.steps
    log({"phase": "test", "after": phase, "test_success": res["success_rate"],
         "test_ci95": res["ci95"], "test_episodes": res["n"]})
    curve = [h for h in run.history if h.get("phase") == "test"]
    write_json_atomic(run.out / "test_curve.json", curve)
    plot_test_curve(curve, run.out / "test_curve.png", cfg.skill)
    run.save()


def plot_test_curve(curve: list[dict], path: Path, skill: str) -> None:
    """Held-out test success (95 % interval) against env steps, written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [c["steps"] for c in curve]
    y = [100 * c["test_success"] for c in curve]
    lo = [100 * c["test_ci95"][0] for c in curve]
    hi = [100 * c["test_ci95"][1] for c in curve]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.fill_between(x, lo, hi, alpha=0.25)
    ax.plot(x, y, marker="o")
    ax.set(xlabel="env steps (DAgger and PPO)", ylabel="test success (%)", ylim=(0, 100),
           title=f"{skill}: held-out test success ({curve[-1]['test_episodes']} episodes)")
    fig.tight_layout()
    save_figure_atomic(fig, path)
