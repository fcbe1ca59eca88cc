"""A recorded episode replayed from its env actions (record["replay"]): the frames of the run that
made the record, whatever process, batch or engine made it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.mediator.video import overlay

if TYPE_CHECKING:
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig


ASK_FLASH_FRAMES = 4  # recorded frames that show an ask's label after it

# The env is deterministic given its reset and actions, so a faithful replay ends where the
# run did to float precision; anything further means another scene, skill set or build.
FINAL_TOLERANCE = 1e-6


class ReplayDiverged(RuntimeError):
    """The replayed episode did not end as its record says (another scene, skill set or build)."""


def stage_line(done) -> str:
    """"stages: S1+ S2- S3-": which of the three stages are done."""
    return "stages: " + " ".join(f"S{k + 1}{'+' if d else '-'}" for k, d in enumerate(done))


def step_lines(title: str, option: str, interactions: int, own: int, switched: int, stages,
               flash: str | None) -> list[str]:
    """The overlay of one recorded step: method, option, asks (the policy's own, the
    switches), stages, and the last ask's label while it flashes."""
    lines = [title, f"option: {option}",
             f"interactions: {interactions} (policy's own {own}, switched {switched})",
             stage_line(stages)]
    return lines + ([flash] if flash else [])


def end_lines(title: str, record: dict) -> list[str]:
    """The overlay of the closing frames: how the episode ended."""
    return [title, f"end: {record['end']}", f"interactions: {record['interactions']}",
            stage_line([record["stage1"], record["stage2"], record["stage3"]])]


def core_env(config: MediatorConfig) -> PickPlaceEnv:
    """The env a MediatorCore of `config` steps (MediatorCore builds its own with this), so
    that a replay steps the same one."""
    return PickPlaceEnv(split=config.split, depth_size=config.render,
                        spec_pool=config.spec_pool, max_episode_steps=config.max_episode_steps)


def replay_episode(record: dict, config: MediatorConfig, stride: int = 2,
                   camera: str = "third_person", title: str = "", hold: int = 10
                   ) -> list[np.ndarray]:
    """Steps a fresh env through the record's env actions from its reset (seed, spec) and
    returns every `stride`-th frame with the option, asks and stages drawn on, each ask
    flashed with what it did, then `hold` frames of how it ended. Raises ReplayDiverged if
    the replay does not end with the record's stages after its env steps."""
    replay = record.get("replay")
    if replay is None:
        raise ValueError(f"the record of seed {record.get('seed')!r} has no 'replay'; evaluate "
                         f"with --replay-seeds {record.get('seed')} (MediatorConfig.replay_seeds)")
    actions, asks = replay["actions"], replay["asks"]
    labels = [label for label, n in replay["labels"] for _ in range(n)]  # one per env step
    if len(labels) != len(actions):
        raise ValueError(f"record['replay'] has {len(actions)} actions and {len(labels)} "
                         "labels; they must be one per env step")
    env = core_env(config)
    try:
        env.reset(seed=record["seed"], options={"spec_index": record["spec_index"]})
        frames: list[np.ndarray] = []
        count = {"asks": 0, "own": 0, "switched": 0, "flash": 0}
        shown: str | None = None
        ended = False
        for step, (action, label) in enumerate(zip(actions, labels, strict=True)):
            while count["asks"] < len(asks) and asks[count["asks"]][0] <= step:
                shown = asks[count["asks"]][1]
                count["asks"] += 1
                count["own"] += shown.endswith("(policy)")
                count["switched"] += " -> " in shown
                count["flash"] = ASK_FLASH_FRAMES
            if ended:
                raise ReplayDiverged(f"seed {record['seed']}: the env ended at step {step} of "
                                     f"the record's {len(actions)}")
            _, _, terminated, truncated, _ = env.step(np.asarray(action, dtype=np.float64))
            ended = terminated or truncated
            if (step + 1) % stride:
                continue
            flash = shown if count["flash"] > 0 else None
            count["flash"] -= flash is not None
            frames.append(overlay(env.render_camera(camera), step_lines(
                title, label, count["asks"], count["own"], count["switched"],
                env._stages.done, flash)))
        stages = [bool(d) for d in env._stages.done]
        state = env.privileged_state()
        final = {"apple_pos": state.apple_pos.tolist(), "base_pose": state.base_pose.tolist()}
        want = replay.get("final", final)
        off = max(float(np.max(np.abs(np.subtract(final[k], want[k])))) for k in final)
        if stages != [record["stage1"], record["stage2"], record["stage3"]] \
                or len(actions) != record["env_steps"] or off > FINAL_TOLERANCE:
            raise ReplayDiverged(f"seed {record['seed']}: the replay reached stages {stages} "
                                 f"in {len(actions)} env steps, {off:.3g} m (rad) from the "
                                 "recorded final poses; the record says "
                                 f"{[record['stage1'], record['stage2'], record['stage3']]} "
                                 f"in {record['env_steps']}")
        frames += [overlay(env.render_camera(camera), end_lines(title, record))] * max(1, hold)
    finally:
        env.close()
    return frames
