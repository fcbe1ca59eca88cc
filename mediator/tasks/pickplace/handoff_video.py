"""Side-by-side RGB videos of one test episode under two asking policies, asks overlaid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from when2ask_manip.mediator.baselines import AskingPolicy
from when2ask_manip.mediator.evaluate import run_episode
from when2ask_manip.mediator.tasks.pickplace.env import MediatorEnv
from when2ask_manip.mediator.video import overlay, write_mp4
from when2ask_manip.options import Option

ASK_FLASH_FRAMES = 4  # recorded frames that show "ASK" after each query


def record_episode(env: MediatorEnv, policy: AskingPolicy, seed: int, spec_index: int,
                   stride: int = 2, camera: str = "third_person", title: str = "",
                   hold: int = 10) -> tuple[list[np.ndarray], dict]:
    """Runs one episode and returns its frames (every `stride`-th env step, Reset Arm steps
    included) with the method, option, interactions and stages drawn on, each ask flashed
    with what it did (ask_label), plus its record (with "ask_labels", one per ask).
    The episode's end state (its final stages and how it ended) closes it for `hold` frames:
    the last step is not always a recorded one, and its stages are counted after it."""
    frames: list[np.ndarray] = []
    count = {"steps": 0, "flash": 0, "own": 0, "switched": 0}
    labels: list[str] = []
    mediator_step = env.step

    def labelled_step(action: int):
        """env.step, then the label of its ask (if it asked), known once the step is over:
        a switch's Reset Arm runs inside the step, before the new option shows."""
        before, decision, asks = env.option, env.core.decision_info(), env.interactions
        out = mediator_step(action)
        if env.interactions > asks:
            label = ask_label(before, env.option, decision, env.config.ask_on_termination)
            count["own"] += label.endswith("(policy)")
            count["switched"] += " -> " in label
            count["flash"] = ASK_FLASH_FRAMES
            labels.append(label)
        return out

    def grab(*_) -> None:  # (env, label, reward, info): MediatorEnv.on_env_step
        count["steps"] += 1
        if count["steps"] % stride:
            return
        stages = env.env._stages.done
        lines = [title, f"option: {env.option.value if env.option else '-'}",
                 f"interactions: {env.interactions} (policy's own {count['own']}, "
                 f"switched {count['switched']})",
                 "stages: " + " ".join(f"S{k + 1}{'+' if d else '-'}"
                                       for k, d in enumerate(stages))]
        if count["flash"] > 0 and labels:
            lines.append(labels[-1])
            count["flash"] -= 1
        frames.append(overlay(env.env.render_camera(camera), lines))

    env.on_env_step, env.step = grab, labelled_step
    try:
        record = run_episode(env, policy, seed, spec_index)
    finally:
        env.on_env_step = None
        del env.step  # the class's step again
    stages = [record["stage1"], record["stage2"], record["stage3"]]
    end = overlay(env.env.render_camera(camera), [
        title, f"end: {record['end']}", f"interactions: {record['interactions']}",
        "stages: " + " ".join(f"S{k + 1}{'+' if d else '-'}" for k, d in enumerate(stages))])
    frames += [end] * max(1, hold)
    return frames, {**record, "ask_labels": labels}


def ask_label(before: Option | None, after: Option | None, decision: dict,
              ask_on_termination: bool) -> str:
    """What an ask did, for the overlay: the option it switched from and to (or kept, or
    restarted), and whose ask it was: forced (no option yet, or the option's termination
    test passed, with asks at termination) or the policy's own. `decision` is the ask's
    decision_info(), read before the step's own test updates it."""
    forced = before is None or (ask_on_termination and bool(decision["option_done"]))
    name = lambda o: o.value if o else "-"  # noqa: E731
    if after is not before:
        what = f"{name(before)} -> {name(after)}"
    elif decision["option_done"]:
        what = f"restarts {name(after)}"
    else:
        what = f"keeps {name(after)}"
    return f">> ASK: {what} " + ("(forced)" if forced else "(policy)")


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
