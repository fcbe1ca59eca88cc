"""Learned skills at any batch size: one forward per skill over the envs that run it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.names import NAV_STOP_GATE, PICK_GRIP_GATE
from when2ask_manip.skills.navigate import check_nav_stop_gate, navigate_gate
from when2ask_manip.skills.pick import check_pick_grip_gate, pick_grip_gate
from when2ask_manip.skills.policy import SkillPolicy
from when2ask_manip.skills.rollout import pool_depth
from when2ask_manip.skills.skill_env import (
    MOBILE_ACTION_INDEX,
    NAV_STOP_DIM,
    SKILL_ACTION_INDEX,
    SKILL_OPTIONS,
    grip_dim,
    option_one_hot,
    skill_of,
    to_env_action,
)
from when2ask_manip.skills.termination import HOLDING_SENSOR


class SkillStepper:
    """One skill policy stepping `n` independent slots (envs), each with its own recurrent
    state and previous action; a call runs one forward over the slots it names.

    nav_stop_gate (Navigate only, one of termination.NAV_STOP_GATES): where the gate's rule
    holds on a step's sensors the skill stops there, base still; the network's own stop output
    still stops it anywhere. "halt" (default): where the sensed test holds with the base
    commanded still, and Navigate(table) with the apple in hand; "in_hand": only the latter;
    "sensed": wherever the sensed test holds; "none": the network alone.

    pick_grip_gate (Pick only, one of termination.PICK_GRIP_GATES): where the gate's rule holds
    the grip output is "close" whatever the network says. "auto" (default): with the apple
    held, and where the sensed apple is within the grasp radius; "hold": only the former, so a
    held apple is never let go; "none": the network alone."""

    def __init__(self, policy: SkillPolicy, skill: str, n: int = 1,
                 deterministic: bool = True, nav_stop_gate: str = NAV_STOP_GATE,
                 pick_grip_gate: str = PICK_GRIP_GATE) -> None:
        check_nav_stop_gate(nav_stop_gate)
        check_pick_grip_gate(pick_grip_gate)
        self.policy, self.skill, self.n, self.deterministic = policy, skill, n, deterministic
        self.nav_stop_gate = nav_stop_gate if skill == "navigate" else "none"
        self.pick_grip_gate = pick_grip_gate if skill == "pick" else "none"
        self.input_size = int(policy.kwargs["input_size"])
        self._h, self._c = policy.initial_state(n)  # (layers, n, hidden) each
        self._prev = torch.zeros(n, policy.action_dim)
        self._start = torch.ones(n, dtype=torch.bool)

    def get_slot(self, slot: int) -> dict[str, torch.Tensor]:
        """One slot's recurrent state, previous action and start flag (copies)."""
        return {"h": self._h[:, slot].clone(), "c": self._c[:, slot].clone(),
                "prev": self._prev[slot].clone(), "start": self._start[slot].clone()}

    def set_slot(self, slot: int, state: dict[str, torch.Tensor]) -> None:
        """Puts get_slot's state into `slot` (any slot: states move between envs)."""
        self._h[:, slot], self._c[:, slot] = state["h"], state["c"]
        self._prev[slot], self._start[slot] = state["prev"], state["start"]

    def reset(self, slots: Sequence[int]) -> None:
        """The named slots start an option: their recurrent state is cleared."""
        idx = torch.as_tensor(list(slots), dtype=torch.long)
        self._h[:, idx] = 0.0
        self._c[:, idx] = 0.0
        self._prev[idx] = 0.0
        self._start[idx] = True

    @torch.no_grad()
    def act(self, slots: Sequence[int], depth: np.ndarray, sensors: np.ndarray,
            options: Sequence[Option]) -> np.ndarray:
        """depth (B, S, S, 1) with S a multiple of the policy's input, sensors (B, 24), the
        option each slot runs -> the skill's own actions (B, A), clipped to [-1, 1]."""
        idx = torch.as_tensor(list(slots), dtype=torch.long)
        x = {"depth": torch.as_tensor(pool_depth(depth, self.input_size), dtype=torch.float32),
             "sensors": torch.as_tensor(sensors, dtype=torch.float32),
             "option": torch.as_tensor(np.stack([option_one_hot(o) for o in options]))}
        x = {k: v[None] for k, v in x.items()}  # (1, B, ...): one time step
        state = (self._h[:, idx], self._c[:, idx])
        mean, _, (h, c) = self.policy(x, self._prev[idx][None], self._start[idx][None], state)
        act = mean if self.deterministic else self.policy.distribution(mean).sample()
        act = act[0].clamp(-1.0, 1.0)  # (B, A)
        if self.nav_stop_gate != "none":
            act = self._gate(act, sensors, options)
        if self.pick_grip_gate != "none":
            closed = pick_grip_gate(self.pick_grip_gate, sensors)  # (B,)
            if closed.any():
                act = act.clone()
                # the recurrent input gets the executed grip
                act[torch.as_tensor(closed), grip_dim(act.shape[1])] = 1.0
        self._h[:, idx], self._c[:, idx] = h, c
        self._prev[idx] = act
        self._start[idx] = False
        return act.numpy().astype(np.float64)

    def _gate(self, act: torch.Tensor, sensors: np.ndarray, options: Sequence[Option]
              ) -> torch.Tensor:
        """act (B, 4) with the stop set, and the base still, where the gate's rule holds
        (the recurrent input gets what was executed, as with the network's own stop)."""
        base = act[:, :NAV_STOP_DIM].numpy()  # (B, 3): forward, lateral, yaw rate
        gated = [i for i, o in enumerate(options)
                 if navigate_gate(self.nav_stop_gate, o, sensors[i], base[i])]
        if gated:
            act = act.clone()
            act[gated] = 0.0  # forward, lateral, yaw rate: hold still on the stop step
            act[gated, NAV_STOP_DIM] = 1.0
        return act


class ComposedSkillPolicy:
    """A mobile Pick or Place (habitat-lab's, which drive the base) made of two trained
    networks: Navigate's drives to the object until it stops (its stop output, or its sensed
    success test with the base commanded still: the shipped Navigate's "halt" rule, part of
    this skill whatever the regime), then the arm-only skill's works from where the base
    stopped, base still. (A single network trained for it did not learn the reach after the
    drive: docs/habitat_regime.md.)"""

    def __init__(self, drive: SkillPolicy, arm: SkillPolicy, skill: str) -> None:
        if skill not in ("pick", "place"):
            raise ValueError(f"a composed skill is pick or place, not {skill!r}")
        if drive.action_dim != len(SKILL_ACTION_INDEX["navigate"]) or \
                arm.action_dim != len(SKILL_ACTION_INDEX[skill]):
            raise ValueError(f"a composed {skill} takes a Navigate network (4 actions) and an "
                             f"arm-only {skill} network (8); got {drive.action_dim} and "
                             f"{arm.action_dim}")
        if drive.kwargs["input_size"] != arm.kwargs["input_size"]:
            raise ValueError("the composed networks read depth of different sizes: "
                             f"{drive.kwargs['input_size']} and {arm.kwargs['input_size']}")
        self.drive, self.arm, self.skill = drive, arm, skill
        self.action_dim = len(MOBILE_ACTION_INDEX)
        self.kwargs = {**arm.kwargs, "action_dim": self.action_dim}


class ComposedStepper:
    """SkillStepper's interface over a ComposedSkillPolicy: per slot a phase, "drive" (the
    Navigate network towards the option's object, grip kept) until it stops (its stop output
    or the shipped Navigate's stop gate), a still step, then "arm" (the arm network from a
    fresh recurrent state). Actions (B, 11): base, arm, grip, as a mobile skill's."""

    # where the arm network's outputs go among the 11 mobile dims
    _ARM_DIMS = {k: [MOBILE_ACTION_INDEX.index(d) for d in SKILL_ACTION_INDEX[k]]
                 for k in ("pick", "place")}
    _GRIP = MOBILE_ACTION_INDEX.index(10)

    def __init__(self, policy: ComposedSkillPolicy, n: int = 1,
                 deterministic: bool = True) -> None:
        self.policy, self.skill = policy, policy.skill
        # the drive's stop is the composed skill's own rule; the regime's gates are not its
        self.drive = SkillStepper(policy.drive, "navigate", n, deterministic, NAV_STOP_GATE)
        self.arm = SkillStepper(policy.arm, policy.skill, n, deterministic,
                                pick_grip_gate="none")
        self.nav_stop_gate, self.pick_grip_gate = "none", "none"
        self.target = Option.NAVIGATE_TABLE if policy.skill == "pick" else Option.NAVIGATE_SINK
        self._arm_phase = torch.zeros(n, dtype=torch.bool)

    def get_slot(self, slot: int) -> dict:
        return {"drive": self.drive.get_slot(slot), "arm": self.arm.get_slot(slot),
                "arm_phase": self._arm_phase[slot].clone()}

    def set_slot(self, slot: int, state: dict) -> None:
        self.drive.set_slot(slot, state["drive"])
        self.arm.set_slot(slot, state["arm"])
        self._arm_phase[slot] = state["arm_phase"]

    def reset(self, slots: Sequence[int]) -> None:
        self.drive.reset(slots)
        self.arm.reset(slots)
        self._arm_phase[torch.as_tensor(list(slots), dtype=torch.long)] = False

    def act(self, slots: Sequence[int], depth: np.ndarray, sensors: np.ndarray,
            options: Sequence[Option]) -> np.ndarray:
        """As SkillStepper.act, (B, 11) in MOBILE_ACTION_INDEX order."""
        out = np.zeros((len(slots), self.policy.action_dim))
        arm = [i for i, s in enumerate(slots) if self._arm_phase[s]]
        drive = [i for i, s in enumerate(slots) if not self._arm_phase[s]]
        if drive:
            a = self.drive.act([slots[i] for i in drive], depth[drive], sensors[drive],
                               [self.target] * len(drive))  # (k, 4): base (3), stop
            holding = sensors[drive, HOLDING_SENSOR] > 0.5
            stopped = a[:, NAV_STOP_DIM] > 0
            out[drive, :NAV_STOP_DIM] = np.where(stopped[:, None], 0.0, a[:, :NAV_STOP_DIM])
            out[drive, self._GRIP] = np.where(holding, 1.0, -1.0)  # the grip as it is
            done = [slots[i] for i, st in zip(drive, stopped, strict=True) if st]
            if done:  # the arm starts on the next step, from a fresh state
                self.arm.reset(done)
                self._arm_phase[torch.as_tensor(done, dtype=torch.long)] = True
        if arm:
            a = self.arm.act([slots[i] for i in arm], depth[arm], sensors[arm],
                             [options[i] for i in arm])  # (k, 8): arm (7), grip
            out[np.ix_(arm, self._ARM_DIMS[self.skill])] = a
        return out


def make_stepper(policy: SkillPolicy | ComposedSkillPolicy, skill: str, n: int = 1,
                 deterministic: bool = True, nav_stop_gate: str = NAV_STOP_GATE,
                 pick_grip_gate: str = PICK_GRIP_GATE) -> SkillStepper | ComposedStepper:
    """The stepper of a skill's policy: a SkillStepper, or a ComposedStepper for a composed
    one (which takes no gates: its drive stops by its own rule, its arm has no grip gate)."""
    if isinstance(policy, ComposedSkillPolicy):
        return ComposedStepper(policy, n, deterministic)
    return SkillStepper(policy, skill, n, deterministic, nav_stop_gate, pick_grip_gate)


class BatchedActor:
    """The learned actor of `n` envs: per skill one SkillStepper; `act` groups the requests
    by skill so that each skill runs one forward per step."""

    def __init__(self, policies: dict[str, SkillPolicy], n: int, deterministic: bool = True,
                 nav_stop_gate: str = NAV_STOP_GATE,
                 pick_grip_gate: str = PICK_GRIP_GATE) -> None:
        self.steppers = {name: make_stepper(p, name, n, deterministic, nav_stop_gate,
                                            pick_grip_gate)
                         for name, p in policies.items()}
        self.n = n

    def options(self) -> list[Option]:
        """The options this actor runs."""
        return [o for name in self.steppers for o in SKILL_OPTIONS[name]]

    def start(self, slot: int, option: Option) -> None:
        """Env `slot` starts `option`: its skill's recurrent state there is cleared."""
        self.steppers[skill_of(option)].reset([slot])

    def get_slot(self, slot: int) -> dict[str, dict]:
        """Every skill's state in env `slot` (set_slot puts it into any slot)."""
        return {name: s.get_slot(slot) for name, s in self.steppers.items()}

    def set_slot(self, slot: int, state: dict[str, dict]) -> None:
        for name, s in self.steppers.items():
            s.set_slot(slot, state[name])

    def act(self, requests: dict[int, tuple[Option, dict[str, np.ndarray]]]
            ) -> dict[int, np.ndarray]:
        """{slot: (option, observation)} -> {slot: the 12-d env action}."""
        by_skill: dict[str, list[int]] = {}
        for slot, (option, _) in requests.items():
            by_skill.setdefault(skill_of(option), []).append(slot)
        out: dict[int, np.ndarray] = {}
        for name, slots in by_skill.items():
            obs = [requests[s][1] for s in slots]
            sensors = np.stack([o["sensors"] for o in obs])
            acts = self.steppers[name].act(slots, np.stack([o["depth"] for o in obs]), sensors,
                                           [requests[s][0] for s in slots])
            for k, s in enumerate(slots):
                out[s] = to_env_action(name, acts[k], bool(sensors[k, HOLDING_SENSOR] > 0.5))
        return out


class LearnedSkill(Skill):
    """A trained skill policy run step by step with its recurrent state; reads only `obs`
    (a batch-1 SkillStepper: the same code as the batched engine)."""

    def __init__(self, policy: SkillPolicy, skill: str, option: Option,
                 deterministic: bool = True, nav_stop_gate: str = NAV_STOP_GATE,
                 pick_grip_gate: str = PICK_GRIP_GATE) -> None:
        if option not in SKILL_OPTIONS[skill]:
            raise ValueError(f"the {skill} skill runs {[o.value for o in SKILL_OPTIONS[skill]]}, "
                             f"not {option.value}")
        super().__init__(option)
        self.policy, self.skill, self.deterministic = policy, skill, deterministic
        self._stepper = make_stepper(policy, skill, 1, deterministic, nav_stop_gate,
                                     pick_grip_gate)

    def reset(self, env: PickPlaceEnv | None) -> None:
        self._stepper.reset([0])

    def get_state(self) -> dict:
        return self._stepper.get_slot(0)

    def set_state(self, state: dict) -> None:
        self._stepper.set_slot(0, state)

    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv | None = None) -> np.ndarray:
        a = self.act_skill(obs)
        return to_env_action(self.skill, a, bool(obs["sensors"][HOLDING_SENSOR] > 0.5))

    def act_skill(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The skill's own action dims, (A,)."""
        return self._stepper.act([0], obs["depth"][None], obs["sensors"][None], [self.option])[0]
