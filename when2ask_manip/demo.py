"""The `when2ask-manip demo` job: the scripted actor on held-out episodes, a table and a video."""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from when2ask_manip.specs import write_json_atomic
from when2ask_manip.video import overlay, write_mp4


@dataclass(frozen=True)
class DemoConfig:
    """Arguments of the demo job."""

    episodes: int = 5  # held-out test episodes to run
    seed: int = 0  # reset seed of the first episode (episode k uses seed + k and spec k)
    out_dir: Path = Path("results/demo")  # where results.json and the video go
    video: bool = True  # record an RGB mp4 of the first episode
    camera: str = "third_person"  # camera for the video
    video_stride: int = 2  # record every n-th control step (20 Hz / 2 = a 10 fps video)


def run_demo(config: DemoConfig) -> dict:
    """Runs the fixed-order scripted actor and writes results.json (and episode_000.mp4)."""
    # The actor lives in `skills`, which builds on this package; import it at run time only.
    from skills.chain import run_chain, summarize
    from when2ask_manip.env import PickPlaceEnv

    if config.episodes <= 0:
        raise ValueError(f"episodes={config.episodes!r}; it must be a positive int")
    env = PickPlaceEnv(split="test", use_depth=False, render_mode="rgb_array")
    frames = []

    def record(env: PickPlaceEnv, label: str, reward: float, info: dict) -> None:
        step = env.privileged_state().step
        if step % config.video_stride == 0:
            frames.append(overlay(env.render_camera(config.camera),
                                  [f"option: {label}", f"step {step}  stage {info['stage']}/3"]))

    results = []
    start = time.perf_counter()
    for k in tqdm(range(config.episodes), desc="demo episodes", unit="ep"):
        on_step = record if (config.video and k == 0) else None
        results.append(run_chain(env, seed=config.seed + k, spec_index=k % len(env.specs),
                                 on_step=on_step))
    wall = time.perf_counter() - start
    env.close()
    config.out_dir.mkdir(parents=True, exist_ok=True)
    fps = max(1, round(env.config.control_hz / config.video_stride))
    video = write_mp4(config.out_dir / "episode_000.mp4", frames, fps) if frames else None
    summary = {
        "actor": "scripted", "split": "test", **summarize(results), "wall_time_s": wall,
        "machine": platform.platform(), "per_episode": [r.to_dict() for r in results],
        "video": str(video) if video else None,
    }
    write_json_atomic(config.out_dir / "results.json", summary)
    return summary


def format_table(summary: dict) -> str:
    """A plain-text table: one row per episode, then the stage success rates."""
    header = ("episode", "spec", "Stage1", "Stage2", "Stage3", "steps")
    rows = [" ".join(f"{h:>{w}}" for h, w in zip(header, (7, 4, 6, 6, 6, 5), strict=True))
            + "  end"]
    mark = {True: "yes", False: "no"}
    for k, r in enumerate(summary["per_episode"]):
        rows.append(f"{k:>7} {r['spec_index']:>4} {mark[r['stage1']]:>6} {mark[r['stage2']]:>6} "
                    f"{mark[r['stage3']]:>6} {r['steps']:>5}  {r['end']}")
    rows.append(f"{'rate':>12} {summary['stage1']:>6.0%} {summary['stage2']:>6.0%} "
                f"{summary['stage3']:>6.0%} {summary['mean_steps']:>5.0f}  (mean steps)")
    return "\n".join(rows)
