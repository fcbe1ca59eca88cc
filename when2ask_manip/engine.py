"""The rollout engine's settings and its episode schedule, one home for every command that runs
episodes."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.specs import SPLIT_SIZES
from when2ask_manip.worker_pool import BACKENDS

# EngineConfig.skill_forward: what runs the learned skills' depth ResNet (skills/onnx_forward.py)
SKILL_FORWARDS = ("torch", "onnxruntime")

Reset = tuple[int, dict | None]  # (reset seed, reset options) of one episode


def check_episodes(episodes: int) -> None:
    """An evaluation's number of episodes: a positive int, or a ValueError naming it."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes={episodes!r} is not allowed; it must be a positive int")


def episode_schedule(episodes: int, seed: int, split: str) -> list[Reset]:
    """Every seeded evaluation's episodes (the asking policies', the chain's, a skill's):
    episode k is reset seed seed + k on spec (seed + k) mod the split's size."""
    check_episodes(episodes)
    if split not in SPLIT_SIZES:
        raise ValueError(f"split={split!r} is not allowed; use one of {sorted(SPLIT_SIZES)}")
    n_specs = SPLIT_SIZES[split]
    return [(seed + k, {"spec_index": (seed + k) % n_specs}) for k in range(episodes)]


class ScheduledLanes(Protocol):
    """What run_schedule drives: lanes (envs, one episode at a time each) that start the
    episodes they are given and step together."""

    def start(self, episodes: dict[int, tuple[int, Reset]]) -> None:
        """Starts episode k of the schedule with its reset in each named lane: {lane: (k,
        reset)}."""

    def step(self, lanes: list[int]) -> dict[int, dict]:
        """One step of each named lane; {lane: the episode's record} where one ended."""


def run_schedule(lanes: ScheduledLanes, num_lanes: int, schedule: Sequence[Reset],
                 progress: Callable[[dict], None] | None = None) -> list[dict]:
    """The episode loop of every evaluation outside the mediator's rollout engine (a skill's,
    a single mediator env's): each of the schedule's episodes once, over `num_lanes` lanes
    (a lane whose episode ends takes the next one, lowest lane first); `progress(record)` as
    each ends; the records in episode order, whatever the number of lanes."""
    pending = iter(range(len(schedule)))
    running: dict[int, int] = {}  # lane -> the index of the episode it runs
    records: dict[int, dict] = {}

    def assign(free: Sequence[int]) -> None:
        todo = {}
        for lane in free:
            k = next(pending, None)
            if k is not None:
                running[lane] = k
                todo[lane] = (k, schedule[k])
        if todo:
            lanes.start(todo)

    assign(range(min(num_lanes, len(schedule))))
    while running:
        ended = lanes.step(sorted(running))
        for lane in sorted(ended):
            records[running.pop(lane)] = ended[lane]
            if progress is not None:
                progress(ended[lane])
        assign(sorted(ended))
    return [records[k] for k in range(len(schedule))]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, which a container or `taskset`
    narrows; os.cpu_count() where the platform has no affinity)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


# The defaults fit the machine: one worker a core, and the main process's forward on every core,
# since with one lane group the forward and the workers' stepping take turns (issue 38).
CORES = available_cores()


@dataclass(frozen=True)
class EngineConfig:
    """How the rollout engine runs: envs, worker processes and threads."""

    num_envs: int = setting(8, low=1)  # envs stepped together, the learned skills batched over them
    # worker processes holding the envs (one a core, at most one an env; 0: in this process)
    workers: int = setting(CORES, low=0)
    # torch threads of the main process (batched forwards: every core, as with one lane group
    # they and the workers' steps take turns; with groups > 1 leave the workers theirs)
    torch_threads: int = setting(CORES, low=1)
    worker_threads: int = setting(1, low=1)  # BLAS / torch threads of each worker
    # lane groups stepped in turn: while the workers step one group, this process computes
    # the next group's learned-skill actions (Sample Factory's double buffering); 1: none
    groups: int = setting(1, low=1)
    # where the workers run: "local" (processes on this machine) or "ray" (Ray actors on any
    # node of a cluster; pip install -e ".[ray]"); the forwards and the planner stay here
    worker_backend: str = setting("local", choices=BACKENDS)
    # worker_backend "ray": "" a Ray instance here, "auto" this machine's cluster, or
    # "host:port"
    ray_address: str = ""
    # the learned skills' depth ResNet: "torch", or "onnxruntime" (one single-threaded ONNX
    # Runtime session a skill, actions within 1e-4; pip install -e ".[onnx]"): ~1.4x faster a
    # forward at 16 envs on 2 quiet cores, far faster beside other jobs, even at 32 envs
    skill_forward: str = setting("torch", choices=SKILL_FORWARDS)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.worker_backend == "ray" and self.workers < 1:
            raise ValueError(f"workers={self.workers!r} is not allowed with worker_backend 'ray'; "
                             "the ray backend runs its envs in actors: use workers >= 1")

    def to_dict(self) -> dict:
        return {"num_envs": self.num_envs, "workers": self.workers,
                "torch_threads": self.torch_threads, "worker_threads": self.worker_threads,
                "groups": self.groups,
                # (the backend only where it is not the default: old records stay comparable)
                **({"worker_backend": self.worker_backend} if self.worker_backend != "local"
                   else {}),
                **({"skill_forward": self.skill_forward} if self.skill_forward != "torch"
                   else {})}
