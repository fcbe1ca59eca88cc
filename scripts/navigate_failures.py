"""Traces a learned Navigate on the test episodes it fails (did it reach the sensed goal and not
stop, or never get there?) and splits its success by how episodes start."""

from __future__ import annotations

import json

import numpy as np

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.options import Option
from when2ask_manip.skills.checkpoint import load_skill_policy, skill_depth_size
from when2ask_manip.skills.failure_replay import (
    parse_failure_replay_args,
    replay_failures,
    replay_options,
)
from when2ask_manip.skills.learned import SkillStepper
from when2ask_manip.skills.navigate import NAV_TARGET_SENSORS, navigate_succeeded
from when2ask_manip.skills.skill_env import NAV_STOP_DIM, SkillEnv, SkillEnvConfig


class NavigateTrace:
    """One replayed Navigate episode (failure_replay.StepTrace); per step, whether the sensed
    test would pass if the policy stopped there ("at goal") and its stop output."""

    def __init__(self, env: SkillEnv, seed: int, obs: dict, info: dict) -> None:
        self.env, self.seed = env, seed
        self.option = Option(info["option"])
        self.holding = env.env.privileged_state().holding
        self.goal = env.goal_pose()  # the expert's approach pose: where its stop labels are
        self.at_goal, self.stop_out, self.dist, self.bearing, self.pose_err = [], [], [], [], []
        self.i_dist, self.i_bearing = NAV_TARGET_SENSORS[self.option]

    def before(self, obs: dict, action: np.ndarray) -> None:
        self.at_goal.append(navigate_succeeded(self.option, obs["sensors"]))
        base = self.env.env.privileged_state().base_pose
        self.pose_err.append(float(np.linalg.norm(base[:2] - self.goal[:2])))
        self.stop_out.append(float(action[NAV_STOP_DIM]))
        self.dist.append(float(obs["sensors"][self.i_dist]))
        self.bearing.append(float(obs["sensors"][self.i_bearing]))

    def after(self) -> None:
        pass

    def record(self, info: dict, truncated: bool) -> dict:
        at, stops = np.asarray(self.at_goal), np.asarray(self.stop_out)
        return {"seed": self.seed, "spec_index": info["spec_index"],
                "option": self.option.value, "success": bool(info["success"]),
                "timeout": truncated, "steps": len(at), "holding_at_start": bool(self.holding),
                "steps_at_goal": int(at.sum()),
                "first_at_goal": int(np.argmax(at)) if at.any() else None,
                "max_stop_at_goal": float(stops[at].max()) if at.any() else None,
                "min_distance": round(min(self.dist), 3),
                "min_base_to_approach_pose": round(min(self.pose_err), 3),
                "final_base_to_approach_pose": round(self.pose_err[-1], 3),
                "final_distance": round(self.dist[-1], 3),
                "final_bearing": round(self.bearing[-1], 3)}


def main() -> None:
    args, report = parse_failure_replay_args("navigate", __doc__)
    policy, payload = load_skill_policy(args.checkpoint)
    env = SkillEnv(SkillEnvConfig(skill="navigate", split="test",
                                  depth_size=skill_depth_size(payload),
                                  nav_handoff_prob=report["nav_handoff_prob"]))
    # The replay stops as the report's episodes did (reports before the stop gate: no gate).
    stepper = SkillStepper(policy, "navigate", 1,
                           nav_stop_gate=report.get("nav_stop_gate", "none"))
    # Success by target and by whether the episode starts with the apple in hand (a reset
    # alone tells), over every episode of the report.
    slices: dict[str, list[int]] = {}
    for e in report["episodes"]:
        env.reset(seed=e["seed"], options=replay_options(report, e))
        key = f"{e['option']}, apple in hand: {env.env.privileged_state().holding}"
        hits = slices.setdefault(key, [0, 0])
        hits[0] += bool(e["success"])
        hits[1] += 1
    records = replay_failures(env, stepper, report, NavigateTrace)
    env.close()
    counts: dict[str, dict[str, int]] = {}
    for r in records:
        kind = ("success on replay" if r["success"] else
                # Navigate(table) with the apple in hand: the sensed test (the apple near and
                # ahead) holds everywhere, so only the stop output decides
                "time-out, apple in hand" if r["timeout"] and r["holding_at_start"]
                and r["option"] == Option.NAVIGATE_TABLE.value else
                "time-out, reached the goal" if r["timeout"] and r["steps_at_goal"] else
                "time-out, never at the goal" if r["timeout"] else "wrong stop")
        counts.setdefault(r["option"], {}).setdefault(kind, 0)
        counts[r["option"]][kind] += 1
    write_json_atomic(args.out, {"checkpoint": str(args.checkpoint), "report": str(args.report),
                                 "success_by_start": {k: {"success": v[0], "episodes": v[1]}
                                                      for k, v in sorted(slices.items())},
                                 "failures": counts, "episodes": records})
    print(json.dumps({"success_by_start": slices, "failures": counts}, indent=1))


if __name__ == "__main__":
    main()
