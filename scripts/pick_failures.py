"""Traces a learned Pick on the test episodes it fails: was the apple ever held, how close the
grip site came to it, and with which grip output, where the apple ended, and (the habitat
regime's mobile Pick) how near the base came to the standing point its drive should reach."""

from __future__ import annotations

import json

import numpy as np

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.options import Option
from when2ask_manip.sim import GRASP_RADIUS
from when2ask_manip.skills.checkpoint import load_skill_policy, skill_depth_size
from when2ask_manip.skills.failure_replay import parse_failure_replay_args, replay_options
from when2ask_manip.skills.learned import SkillStepper
from when2ask_manip.skills.pick import APPLE_REL_EE_SENSORS
from when2ask_manip.skills.skill_env import PICK_GRIP_DIM, SkillEnv, SkillEnvConfig
from when2ask_manip.skills.termination import HOLDING_SENSOR


def trace_episode(env: SkillEnv, stepper: SkillStepper, seed: int,
                  options: dict | None = None) -> dict:
    """One episode with deterministic actions, replayed as the report ran it (`options`:
    failure_replay.replay_options)."""
    obs, info = env.reset(seed=seed, options=options)
    stepper.reset([0])
    start = env.env.privileged_state()
    stand = start.spec.table_approach()[:2]  # where the mobile (habitat) Pick's drive ends
    base_closest = float("inf")
    first_held, in_reach, grip_in_reach, closest = None, 0, [], float("inf")
    steps = 0
    while True:
        act = stepper.act([0], obs["depth"][None], obs["sensors"][None], [Option.PICK])[0]
        gap = float(np.linalg.norm(obs["sensors"][APPLE_REL_EE_SENSORS]))
        closest = min(closest, gap)
        if gap < GRASP_RADIUS and obs["sensors"][HOLDING_SENSOR] < 0.5:
            in_reach += 1
            grip_in_reach.append(float(act[PICK_GRIP_DIM]))
        obs, _, term, trunc, info = env.step(act)
        steps += 1
        state = env.env.privileged_state()
        base_closest = min(base_closest, float(np.linalg.norm(state.base_pose[:2] - stand)))
        if state.holding and first_held is None:
            first_held = steps
        if term or trunc:
            break
    return {"seed": seed, "spec_index": info["spec_index"], "success": bool(info["success"]),
            "timeout": bool(trunc), "steps": steps, "first_held": first_held,
            "holding_at_end": bool(state.holding), "on_floor": bool(state.on_floor),
            "closest_apple_to_grip_site": round(closest, 3),
            "steps_in_grasp_reach_not_held": in_reach,
            "max_grip_output_in_reach": round(max(grip_in_reach), 3) if grip_in_reach else None,
            "apple_moved_xy": round(float(np.linalg.norm(state.apple_pos[:2]
                                                         - start.apple_pos[:2])), 3),
            "base_start_to_standing_point": round(float(np.linalg.norm(
                start.base_pose[:2] - stand)), 3),
            "base_closest_to_standing_point": round(base_closest, 3),
            "base_end_to_standing_point": round(float(np.linalg.norm(
                state.base_pose[:2] - stand)), 3)}


def main() -> None:
    args, report = parse_failure_replay_args("pick", __doc__)
    policy, payload = load_skill_policy(args.checkpoint)
    definitions = report.get("definitions", "benchmark")  # habitat: the mobile Pick
    env = SkillEnv(SkillEnvConfig(skill="pick", split="test", definitions=definitions,
                                  depth_size=skill_depth_size(payload)))
    # The replay grips as the report's episodes did (reports before the grip gate: none).
    stepper = SkillStepper(policy, "pick", 1,
                           pick_grip_gate=report.get("pick_grip_gate", "none"))
    records = []
    for e in [e for e in report["episodes"] if not e["success"]]:
        records.append(trace_episode(env, stepper, e["seed"], replay_options(report, e)))
        print(json.dumps(records[-1]), flush=True)
    env.close()
    counts: dict[str, int] = {}
    for r in records:
        kind = ("success on replay" if r["success"] else
                "time-out, holding" if r["timeout"] and r["holding_at_end"] else
                "time-out, never held" if r["timeout"] and r["first_held"] is None else
                "time-out, let go" if r["timeout"] else
                "on the floor, never held" if r["first_held"] is None else "dropped")
        counts[kind] = counts.get(kind, 0) + 1
    write_json_atomic(args.out, {"checkpoint": str(args.checkpoint), "report": str(args.report),
                                 "pick_grip_gate": stepper.pick_grip_gate, "failures": counts,
                                 "episodes": records})
    print(json.dumps({"failures": counts}, indent=1))


if __name__ == "__main__":
    main()
