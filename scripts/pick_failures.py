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
from when2ask_manip.skills.failure_replay import parse_failure_replay_args, replay_failures
from when2ask_manip.skills.learned import SkillStepper
from when2ask_manip.skills.pick import APPLE_REL_EE_SENSORS
from when2ask_manip.skills.skill_env import PICK_GRIP_DIM, SkillEnv, SkillEnvConfig
from when2ask_manip.skills.termination import HOLDING_SENSOR


class PickTrace:
    """One replayed Pick episode (failure_replay.StepTrace): was the apple ever held, how
    close the grip site came with which grip output, where the apple and the base ended."""

    option = Option.PICK

    def __init__(self, env: SkillEnv, seed: int, obs: dict, info: dict) -> None:
        self.env, self.seed = env, seed
        self.start = env.env.privileged_state()
        self.stand = self.start.spec.table_approach()[:2]  # where the mobile Pick's drive ends
        self.base_closest = self.closest = float("inf")
        self.first_held, self.in_reach, self.grip_in_reach, self.steps = None, 0, [], 0

    def before(self, obs: dict, action: np.ndarray) -> None:
        gap = float(np.linalg.norm(obs["sensors"][APPLE_REL_EE_SENSORS]))
        self.closest = min(self.closest, gap)
        if gap < GRASP_RADIUS and obs["sensors"][HOLDING_SENSOR] < 0.5:
            self.in_reach += 1
            self.grip_in_reach.append(float(action[PICK_GRIP_DIM]))

    def after(self) -> None:
        self.steps += 1
        state = self.env.env.privileged_state()
        self.base_closest = min(self.base_closest,
                                float(np.linalg.norm(state.base_pose[:2] - self.stand)))
        if state.holding and self.first_held is None:
            self.first_held = self.steps

    def record(self, info: dict, truncated: bool) -> dict:
        state, start, stand = self.env.env.privileged_state(), self.start, self.stand
        grips = self.grip_in_reach
        return {"seed": self.seed, "spec_index": info["spec_index"],
                "success": bool(info["success"]), "timeout": truncated, "steps": self.steps,
                "first_held": self.first_held, "holding_at_end": bool(state.holding),
                "on_floor": bool(state.on_floor),
                "closest_apple_to_grip_site": round(self.closest, 3),
                "steps_in_grasp_reach_not_held": self.in_reach,
                "max_grip_output_in_reach": round(max(grips), 3) if grips else None,
                "apple_moved_xy": round(float(np.linalg.norm(state.apple_pos[:2]
                                                             - start.apple_pos[:2])), 3),
                "base_start_to_standing_point": round(float(np.linalg.norm(
                    start.base_pose[:2] - stand)), 3),
                "base_closest_to_standing_point": round(self.base_closest, 3),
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
    records = replay_failures(env, stepper, report, PickTrace)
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
