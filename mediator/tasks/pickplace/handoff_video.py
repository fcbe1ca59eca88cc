"""Side-by-side RGB videos of one test episode under two asking policies, replayed from their
records (replay.py), asks overlaid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from when2ask_manip.config import PickPlaceConfig
from when2ask_manip.mediator.tasks.pickplace.replay import replay_episode
from when2ask_manip.mediator.video import write_mp4

__all__ = ["ask_labels", "pick_handoff_failure", "replayed_pair", "side_by_side",
           "strip_replays", "write_handoff_video"]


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


def replayed_pair(left: list[dict], right: list[dict], seed: int | None = None
                  ) -> tuple[dict, dict, bool] | None:
    """Two methods' records of the episode to film, among those both replayed (paired by
    seed, whatever episodes each covers): `seed`'s, or the first where the left fails and the
    right gets further (pick_handoff_failure), else the first; and whether it was such a
    failure. None if no episode was replayed in both."""
    by_seed = {r["seed"]: r for r in right if "replay" in r}
    pairs = [(a, by_seed[a["seed"]]) for a in left
             if "replay" in a and a["seed"] in by_seed and seed in (None, a["seed"])]
    if not pairs:
        return None
    found = pick_handoff_failure([a for a, _ in pairs], [b for _, b in pairs])
    a, b = next(((x, y) for x, y in pairs if x is found), pairs[0])
    return a, b, found is not None


def strip_replays(records: list[dict]) -> list[dict]:
    """The records without their replays' actions (what a report file keeps)."""
    return [{k: v for k, v in r.items() if k != "replay"} for r in records]


def ask_labels(record: dict) -> list[str]:
    """What each ask of a replayed record did, as the video overlays it."""
    return [label for _, label in record["replay"]["asks"]]


def write_handoff_video(path: Path, left: dict, right: dict, config, titles: tuple[str, str],
                        stride: int = 2) -> dict:
    """Replays two records of the same episode (each with its "replay", made under `config`:
    a MediatorConfig) side by side into an mp4; returns where, which episode, and both
    records with their ask labels (not their actions)."""
    if (left["seed"], left["spec_index"]) != (right["seed"], right["spec_index"]):
        raise ValueError(f"the records are of different episodes: seed {left['seed']} spec "
                         f"{left['spec_index']} and seed {right['seed']} spec "
                         f"{right['spec_index']}")
    fps = max(1, round(PickPlaceConfig().control_hz / stride))  # the env's real time
    frames = side_by_side(replay_episode(left, config, stride, title=titles[0], hold=fps),
                          replay_episode(right, config, stride, title=titles[1], hold=fps))
    write_mp4(path, frames, fps)
    a, b = strip_replays([left, right])
    return {"video": str(path), "seed": left["seed"], "spec_index": left["spec_index"],
            "left": {**a, "ask_labels": ask_labels(left)},
            "right": {**b, "ask_labels": ask_labels(right)}}
