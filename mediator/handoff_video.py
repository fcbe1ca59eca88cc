"""Side-by-side RGB videos of one test episode under two asking policies, asks overlaid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from when2ask_manip.mediator.baselines import AskingPolicy
from when2ask_manip.mediator.env import MediatorEnv
from when2ask_manip.mediator.evaluate import run_episode
from when2ask_manip.mediator.video import overlay, write_mp4

ASK_FLASH_FRAMES = 4  # recorded frames that show "ASK" after each query


def record_episode(env: MediatorEnv, policy: AskingPolicy, seed: int, spec_index: int,
                   stride: int = 2, camera: str = "third_person", title: str = "",
                   hold: int = 10) -> tuple[list[np.ndarray], dict]:
    """Runs one episode and returns its frames (every `stride`-th env step, Reset Arm steps
    included) with the method, option, interactions and stages drawn on, plus its record.
    The episode's end state (its final stages and how it ended) closes it for `hold` frames:
    the last step is not always a recorded one, and its stages are counted after it."""
    frames: list[np.ndarray] = []
    count = {"steps": 0, "asks_seen": 0, "flash": 0}

    def grab() -> None:
        count["steps"] += 1
        if env.interactions > count["asks_seen"]:
            count["asks_seen"], count["flash"] = env.interactions, ASK_FLASH_FRAMES
        if count["steps"] % stride:
            return
        stages = env.env._stages.done
        lines = [title, f"option: {env.option.value if env.option else '-'}",
                 f"interactions: {env.interactions}",
                 "stages: " + " ".join(f"S{k + 1}{'+' if d else '-'}"
                                       for k, d in enumerate(stages))]
        if count["flash"] > 0:
            lines.append(">> ASK")
            count["flash"] -= 1
        frames.append(overlay(env.env.render_camera(camera), lines))

    env.on_env_step = grab
    try:
        record = run_episode(env, policy, seed, spec_index)
    finally:
        env.on_env_step = None
    stages = [record["stage1"], record["stage2"], record["stage3"]]
    end = overlay(env.env.render_camera(camera), [
        title, f"end: {record['end']}", f"interactions: {record['interactions']}",
        "stages: " + " ".join(f"S{k + 1}{'+' if d else '-'}" for k, d in enumerate(stages))])
    frames += [end] * max(1, hold)
    return frames, record


def side_by_side(left: list[np.ndarray], right: list[np.ndarray]) -> list[np.ndarray]:
    """Pairs frames; the shorter episode holds its last frame (darkened) until the other ends."""
    def at(frames: list[np.ndarray], k: int) -> np.ndarray:
        if k < len(frames):
            return frames[k]
        return (frames[-1] * 0.6).astype(np.uint8)

    return [np.concatenate([at(left, k), at(right, k)], axis=1)
            for k in range(max(len(left), len(right)))]


def pick_handoff_failure(baseline: list[dict], candidate: list[dict]) -> dict | None:
    """The first episode (records of two methods on the same episodes, in order) where the
    baseline fails and the candidate succeeds (Stage3), else the first where the baseline
    fails and the candidate reaches a later stage; None if there is neither."""
    stage = lambda r: r["stage1"] + r["stage2"] + r["stage3"]  # noqa: E731
    later = None
    for b, c in zip(baseline, candidate, strict=True):
        if (b["seed"], b["spec_index"]) != (c["seed"], c["spec_index"]):
            raise ValueError(f"records differ in episode: {b['seed']}/{b['spec_index']} vs "
                             f"{c['seed']}/{c['spec_index']}")
        if not b["stage3"] and c["stage3"]:
            return b
        if later is None and not b["stage3"] and stage(c) > stage(b):
            later = b
    return later


def write_handoff_video(path: Path, env: MediatorEnv, left: AskingPolicy, right: AskingPolicy,
                        seed: int, spec_index: int, stride: int = 2,
                        left_title: str | None = None) -> dict:
    """Records both policies on the same episode and writes the side-by-side mp4."""
    fps = max(1, round(env.env.config.control_hz / stride))
    a, rec_a = record_episode(env, left, seed, spec_index, stride,
                              title=left_title or left.name, hold=fps)
    b, rec_b = record_episode(env, right, seed, spec_index, stride, title=right.name, hold=fps)
    write_mp4(path, side_by_side(a, b), fps)
    return {"video": str(path), "seed": seed, "spec_index": spec_index,
            left.name: rec_a, right.name: rec_b}
