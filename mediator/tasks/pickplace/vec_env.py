"""Pick&Place on the rollout engine (a TaskVecEnv over PickPlaceTask), learned skills batched."""

from __future__ import annotations

from collections.abc import Callable, Iterator

from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.rollout_engine import Reset
from when2ask_manip.mediator.task_env import TaskVecEnv
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, PlanFn
from when2ask_manip.mediator.tasks.pickplace.task import PickPlaceTask
from when2ask_manip.options import Option
from when2ask_manip.skills.actor import ACTORS, load_learned_policies
from when2ask_manip.skills.checkpoint import check_render_size
from when2ask_manip.skills.learned import BatchedActor
from when2ask_manip.skills.names import NAV_STOP_GATE, PICK_GRIP_GATE

__all__ = ["EngineConfig", "Reset", "VecMediatorEnv", "check_depth_sizes"]


class VecMediatorEnv(TaskVecEnv):
    """N MediatorEnvs on the rollout engine (task_env.TaskVecEnv over PickPlaceTask): the same
    observation, action, reward and info as MediatorEnv.

    `actor` is "scripted" or "learned" (the shipped skill checkpoints, or `checkpoints`:
    {skill name: path}; `nav_stop_gate`: the learned Navigate's stop gate, `pick_grip_gate`:
    the learned Pick's, skills.learned.SkillStepper); the learned skills run here, batched.

    Episodes: `episodes` yields (seed, reset options) for each new episode in turn (default:
    seeds seed, seed + 1, ... with the spec drawn from the seed, as SB3 would reset)."""

    def __init__(self, planner: PlanFn | None, config: MediatorConfig | None = None,
                 actor: str = "scripted", engine: EngineConfig | None = None,
                 checkpoints: dict | None = None, seed: int = 0,
                 episodes: Iterator[Reset] | None = None,
                 plan_many: Callable[[list[tuple[list[str], Option | None]]], list] | None = None,
                 nav_stop_gate: str = NAV_STOP_GATE,
                 pick_grip_gate: str = PICK_GRIP_GATE) -> None:
        c = config or MediatorConfig()
        e = engine or EngineConfig()
        if actor not in ACTORS:
            raise ValueError(f"actor={actor!r} is not allowed; use one of {ACTORS}")
        self.actor_kind = actor
        batched: BatchedActor | None = None
        if actor == "learned":
            policies, self.skill_payloads = load_learned_policies(checkpoints,
                                                                  c.skill_definitions)
            check_depth_sizes(c.render, self.skill_payloads)
            if e.skill_forward == "onnxruntime":
                from when2ask_manip.skills.onnx_forward import onnxruntime_policy

                policies = {k: onnxruntime_policy(p) for k, p in policies.items()}
            batched = BatchedActor(policies, e.num_envs, nav_stop_gate=nav_stop_gate,
                                   pick_grip_gate=pick_grip_gate)
        # the options the batched skills act for (the engine derives self.learned from them)
        learned = frozenset(batched.options()) if batched else frozenset()
        super().__init__(PickPlaceTask(learned=learned), planner, c, e, seed, episodes,
                         plan_many, batched)


def check_depth_sizes(render: int, payloads: dict[str, dict]) -> None:
    """Every skill can read `render`-pixel depth (see check_render_size)."""
    for p in payloads.values():
        check_render_size(render, p)
