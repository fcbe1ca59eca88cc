"""Per-skill training environments over PickPlaceEnv: one env class, each skill's start
distribution, dense reward and teacher its SkillDefinition's (skills/catalog.py)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.catalog import SKILL_CLASSES
from when2ask_manip.skills.executor import OptionExecutor
from when2ask_manip.skills.expert_actions import wrap_angle
from when2ask_manip.skills.names import SKILL_DEFINITIONS, SKILLS
from when2ask_manip.skills.pick import PickExpert
from when2ask_manip.skills.place import PlaceExpert
from when2ask_manip.skills.privileged_critic import critic_features
from when2ask_manip.skills.termination import (
    HABITAT_BASE_ANGLE_NOISE,
    HABITAT_SPAWN_MAX_DISTANCE,
    TIME_LIMITS,
)
from when2ask_manip.specs import PRE_APPROACH_STANDOFF, SPLIT_SIZES
from when2ask_manip.task import SENSOR_DIM, PrivilegedState

PICK_TEACHERS = ("phased", "funnel")  # see PickExpert
MOBILE_TEACHERS = ("relabel", "settle")  # see MobileExpert
NAV_HANDOFF_TARGETS = ("both", "sink")
OPTIONS = list(Option)
# Which slices of the 12-d env action each skill drives (the rest is held: no base motion for
# Pick/Place, arm still and grip kept for Navigate).
SKILL_ACTION_INDEX = {
    "navigate": (0, 1, 2, 11),  # forward, lateral, yaw rate, stop
    "pick": (3, 4, 5, 6, 7, 8, 9, 10),  # arm joint deltas, grip
    "place": (3, 4, 5, 6, 7, 8, 9, 10),
}
# habitat-lab's Pick and Place drive the base too (arm_action + base_velocity)
MOBILE_ACTION_INDEX = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10)
NAV_STOP_DIM = SKILL_ACTION_INDEX["navigate"].index(11)  # Navigate's stop output (> 0 stops)
PICK_GRIP_DIM = SKILL_ACTION_INDEX["pick"].index(10)  # Pick's grip output (>= 0 closes)
SKILL_OPTIONS = {
    "navigate": (Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK),
    "pick": (Option.PICK,),
    "place": (Option.PLACE,),
}
# The box around the approach pose that Pick's and Place's start distributions cover, and where
# the DAgger labels may stop (stop_label_fraction). Navigate's success is the sensed test in
# skills/termination.py, which the expert's approach pose passes.
NAV_POS_TOLERANCE = 0.15  # m
NAV_YAW_TOLERANCE = 0.2  # rad


def skill_of(option: Option) -> str:
    """The skill name that runs an option."""
    return next(name for name, opts in SKILL_OPTIONS.items() if option in opts)


def option_one_hot(option: Option) -> np.ndarray:
    v = np.zeros(len(OPTIONS), np.float32)
    v[OPTIONS.index(option)] = 1.0
    return v


def skill_action_index(skill: str, action_dim: int | None = None,
                       definitions: str = "benchmark") -> tuple[int, ...]:
    """The env action dims a skill drives: from its definitions, or from a network's action
    size (a Pick or Place with 11 outputs drives the base too)."""
    mobile = definitions == "habitat" if action_dim is None else \
        action_dim == len(MOBILE_ACTION_INDEX)
    return MOBILE_ACTION_INDEX if mobile and skill != "navigate" else SKILL_ACTION_INDEX[skill]


def grip_dim(action_dim: int) -> int:
    """Where a Pick's grip output is among its `action_dim` outputs (>= 0 closes)."""
    return skill_action_index("pick", action_dim).index(10)


def to_env_action(skill: str, action: np.ndarray, holding: bool) -> np.ndarray:
    """The 12-d PickPlaceEnv action for a skill's own action vector (its size says which
    dims it drives: skill_action_index)."""
    full = np.zeros(12)
    full[10] = 1.0 if holding else -1.0  # Navigate keeps the grip as it is
    full[11] = -1.0
    full[list(skill_action_index(skill, len(action)))] = action
    return full


@dataclass(frozen=True)
class SkillEnvConfig:
    """The knobs of one skill's training environment."""

    skill: str = setting("pick", choices=SKILLS)  # navigate, pick or place
    # episode specs: train for training, test for evaluation
    split: str = setting("train", choices=tuple(SPLIT_SIZES))
    depth_size: int = setting(128, low=1)  # rendered head depth side; the policy pools it to
    # its input size
    start_back: float = setting(0.2, low=0)  # m, Pick/Place start: up to this far back from
    # the approach pose
    start_lateral: float = setting(0.2, low=0)  # m, Pick/Place start: up to this far to either
    # side of it
    start_yaw_noise: float = setting(0.3, low=0)  # rad, Pick/Place start: heading offset, ±
    # Navigate: chance of the "other" holding state for a target
    nav_holding_prob: float = setting(0.2, low=0, high=1)
    # Navigate: chance to start where the chain hands over (Navigate(sink) after Pick; and
    # Navigate(table) after Place, where the apple is already in the basin, so that its sensed
    # success test, which looks for the apple, cannot pass: a start for learning not to stop)
    nav_handoff_prob: float = setting(0.0, low=0, high=1)
    # Which Navigate targets those starts serve: "both", or "sink" (only Navigate(sink) after
    # Pick, the hand-off the chain makes; the after-Place start taught Navigate(table) not to
    # stop at the table, 82.5 -> 67.0 % from its own starts, docs/skills_paper_level.md)
    nav_handoff_targets: str = setting("both", choices=NAV_HANDOFF_TARGETS)
    slack_penalty: float = 0.002  # per step
    success_bonus: float = 2.5  # on reaching the sub-goal
    event_bonus: float = 1.0  # grasp (Pick) or release into the basin (Place)
    failure_penalty: float = 1.0  # dropping the apple, a wrong stop, the apple on the floor
    # Navigate: DAgger labels stop inside this share of the box (0: the expert's own stop;
    # habitat's definitions: of NavToObjSuccess's limits, 0: wherever it first holds)
    stop_label_fraction: float = setting(0.0, low=0, high=1)
    # Navigate(table) with the apple in hand: label "stop" at once. Its sensed target, the apple,
    # is then near and ahead wherever the robot is, and no sensor says where the table is: the
    # expert's drive to the table cannot be followed from what the policy senses.
    stop_label_in_hand: bool = False
    # Pick's DAgger labels: "phased" (the expert) or "funnel" (habitat's mobile Pick too)
    pick_teacher: str = setting("phased", choices=PICK_TEACHERS)
    # habitat's mobile Pick and Place labels once the arm has started: "relabel" (drive back
    # to the standing point if the base drifts off before the arm's work begins) or "settle"
    # (the arm finishes from where the base is, the base labelled still)
    mobile_teacher: str = setting("relabel", choices=MOBILE_TEACHERS)
    # whose skill definitions: "benchmark" or "habitat" (SKILL_DEFINITIONS; habitat: Navigate
    # succeeds and its labels stop where habitat-lab's NavToObjSuccess holds, Pick and Place
    # drive the base and start up to 2 m from their object, start_* then unused)
    definitions: str = setting("benchmark", choices=SKILL_DEFINITIONS)

    def __post_init__(self) -> None:
        check_fields(self)


class SkillEnv(gym.Env):
    """One skill's episode: start near its sub-goal, dense reward, ends on success, on a
    failure or at the option's time limit.

    Observation: depth (S, S, 1), sensors (24,), option (4,) one-hot of the running option.
    Action: the skill's own dims (see SKILL_ACTION_INDEX) in [-1, 1].
    info: "success" (the option's termination test passed and the sub-goal holds)."""

    metadata = {"render_modes": []}

    def __init__(self, config: SkillEnvConfig | None = None, **kwargs: Any) -> None:
        self.config = config if config is not None else SkillEnvConfig(**kwargs)
        c = self.config
        self.skill = c.skill
        self.env = PickPlaceEnv(split=c.split, depth_size=c.depth_size,
                                max_episode_steps=10_000)
        self.observation_space = spaces.Dict({
            "depth": spaces.Box(0.0, 1.0, (c.depth_size, c.depth_size, 1), np.float32),
            "sensors": spaces.Box(-10.0, 10.0, (SENSOR_DIM,), np.float32),
            "option": spaces.Box(0.0, 1.0, (len(OPTIONS),), np.float32),
        })
        self.action_index = self.action_index_of(c)
        n = len(self.action_index)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.option = SKILL_OPTIONS[c.skill][0]
        self.definition = SKILL_CLASSES[c.skill]()  # what the skill is (its start, reward...)
        self._expert = None

    @staticmethod
    def action_index_of(config: SkillEnvConfig) -> tuple[int, ...]:
        """The env action dims a skill env's actions drive."""
        return skill_action_index(config.skill, definitions=config.definitions)

    # ------------------------------------------------------------------------------ episodes
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        obs, info = self.env.reset(seed=int(rng.integers(2**31)), options=options)
        self.option, obs, holding = self.definition.start(self, obs)
        if holding:
            obs = self.env.start_holding()
        state = self.env.privileged_state()
        self._steps = 0
        self.event = False  # the skill's event bonus paid (Pick: grasped; Place: released in)
        self.released = 0  # steps since the apple left the grip (Place)
        self.was_holding = state.holding  # the holding state the last step ended in
        self._potential = self.definition.potential(self, state)
        self._expert = None
        return self._obs(obs), {"success": False, "option": self.option.value,
                                "spec_index": info["spec_index"]}

    def step(self, action: np.ndarray):
        c = self.config
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}; the {self.skill} skill takes "
                             f"{self.action_space.shape}")
        # was_holding is the holding state the last step ended in: no second state read.
        obs, _, terminated, truncated, info = self.env.step(
            to_env_action(self.skill, action, self.was_holding))
        self._steps += 1
        state = self.env.privileged_state()
        potential = self.definition.potential(self, state)
        reward = potential - self._potential - c.slack_penalty
        self._potential = potential
        bonus, success, failure = self.definition.judge(
            self, state, obs, info, terminated and state.on_floor or truncated)
        reward += bonus
        self.was_holding = state.holding
        if success:
            reward += c.success_bonus
        elif failure:
            reward -= c.failure_penalty
        timeout = self._steps >= TIME_LIMITS[self.option]
        done = success or failure
        info = {"success": success, "option": self.option.value,
                "spec_index": info["spec_index"]}
        return self._obs(obs), float(reward), done, timeout and not done, info

    def start_near(self, goal: np.ndarray) -> dict[str, np.ndarray]:
        """Teleports the base to a noisy pose behind `goal` (x, y, yaw): offsets in the approach
        frame, never forward, where the table or counter edge is only a few centimetres ahead
        of the footprint."""
        c, rng = self.config, self.np_random
        back = rng.uniform(0.0, c.start_back)
        side = rng.uniform(-c.start_lateral, c.start_lateral)
        heading = goal[2]
        offset = (-back * np.array([np.cos(heading), np.sin(heading)])
                  + side * np.array([-np.sin(heading), np.cos(heading)]))
        pose = np.array([goal[0] + offset[0], goal[1] + offset[1],
                         heading + rng.uniform(-c.start_yaw_noise, c.start_yaw_noise)])
        return self.env.teleport_base(pose)

    def spawn_near(self, target: np.ndarray) -> dict[str, np.ndarray]:
        """habitat-lab's Pick and Place start (get_robot_spawns): a free base pose within
        HABITAT_SPAWN_MAX_DISTANCE of the object (xy `target`), from which the standing point
        can be reached, turned towards the object with normal noise of
        HABITAT_BASE_ANGLE_NOISE."""
        rng, spec = self.np_random, self.env.episode_spec
        plan = spec.floor_plan()
        # reachable: a path to the lining-up pose in front of it, as Navigate's expert drives
        lining_up = spec.table_approach(PRE_APPROACH_STANDOFF) if self.skill == "pick" \
            else spec.sink_approach(PRE_APPROACH_STANDOFF)
        for _ in range(200):  # habitat-lab's num_spawn_attempts
            r = HABITAT_SPAWN_MAX_DISTANCE * np.sqrt(rng.random())
            a = rng.uniform(-np.pi, np.pi)
            xy = np.asarray(target) + r * np.array([np.cos(a), np.sin(a)])
            if plan.is_free(xy, margin=0.02) and plan.shortest_path(xy, lining_up[:2],
                                                                    margin=0.03):
                break
        else:  # no free spawn drawn (not seen on the shipped specs): the lining-up pose
            xy = lining_up[:2]
        heading = np.arctan2(target[1] - xy[1], target[0] - xy[0])
        yaw = wrap_angle(heading + rng.normal(0.0, HABITAT_BASE_ANGLE_NOISE))
        return self.env.teleport_base(np.array([xy[0], xy[1], yaw]))

    def hand_over(self, before: Option) -> dict[str, np.ndarray]:
        """The state in which the chain starts Navigate: the scripted expert of the option
        `before` it (Pick: at the table; Place: at the counter, holding) played from that
        option's start until its termination test or time limit, then Reset Arm. Its end
        state (the arm's servo lag, the apple in the fingers) differs from a teleported start
        with the arm at rest, and the learner must not mistake it for its own goal."""
        spec = self.env.episode_spec
        obs = self.start_near(spec.table_approach() if before is Option.PICK
                               else spec.sink_approach())
        if before is Option.PLACE:
            obs = self.env.start_holding()
        executor = OptionExecutor(self.env, {before: PickExpert() if before is Option.PICK
                                             else PlaceExpert()})
        executor.begin(obs)
        executor.run(before)
        executor.run_reset_arm()
        return executor.obs

    # ----------------------------------------------------------------------------- sub-goals
    def goal_pose(self) -> np.ndarray:
        spec = self.env.episode_spec
        return spec.table_approach() if self.option is Option.NAVIGATE_TABLE \
            else spec.sink_approach()

    def at_goal(self, state: PrivilegedState, fraction: float = 1.0) -> bool:
        """Within the approach pose's box (`fraction` scales both tolerances): where the DAgger
        labels may stop."""
        goal = self.goal_pose()
        yaw_err = abs(wrap_angle(state.base_pose[2] - goal[2]))
        return bool(np.linalg.norm(state.base_pose[:2] - goal[:2]) < fraction * NAV_POS_TOLERANCE
                    and yaw_err < fraction * NAV_YAW_TOLERANCE)

    def _obs(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {"depth": obs["depth"], "sensors": obs["sensors"],
                "option": option_one_hot(self.option)}

    # ------------------------------------------------------------------------------ labels
    def expert_action(self) -> np.ndarray:
        """The skill's teacher's action in this skill's dims (a DAgger label). The teacher
        shadows the episode from its start, whoever is acting."""
        env = self.env
        if self._expert is None:
            self._expert = self.definition.teacher(self)
            self._expert.reset(env)
        elif self._steps % 10 == 0:  # the learner may have left the expert's path
            self.definition.replan(self, self._expert)
        full = self.definition.relabel(self, self._expert.act(env._last_obs, env))
        return full[list(self.action_index)].astype(np.float32)

    def critic_state(self) -> np.ndarray:
        """What the asymmetric critic reads in this state (skills/privileged_critic.py); the
        goal is the running option's approach pose (Pick's: the table's)."""
        spec = self.env.episode_spec
        goal = spec.sink_approach() if self.option in (Option.NAVIGATE_SINK, Option.PLACE) \
            else spec.table_approach()
        return critic_features(self.env.privileged_state(), goal,
                               self._steps / TIME_LIMITS[self.option], self.event)

    def close(self) -> None:
        self.env.close()
