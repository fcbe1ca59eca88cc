"""The rollout engine's settings, one home for every command that runs it."""

from __future__ import annotations

from dataclasses import dataclass

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.worker_pool import BACKENDS


@dataclass(frozen=True)
class EngineConfig:
    """How the rollout engine runs: envs, worker processes and threads."""

    num_envs: int = setting(8, low=1)  # envs stepped together, the learned skills batched over them
    workers: int = setting(2, low=0)  # worker processes holding the envs (2 for 2 cores; 0: here)
    torch_threads: int = setting(2, low=1)  # torch threads of the main process (batched forwards)
    worker_threads: int = setting(1, low=1)  # BLAS / torch threads of each worker
    # lane groups stepped in turn: while the workers step one group, this process computes
    # the next group's learned-skill actions (Sample Factory's double buffering); 1: none
    groups: int = setting(1, low=1)
    # where the workers run: "local" (processes on this machine) or "ray" (Ray actors on any
    # node of a cluster; pip install -e ".[ray]"); the forwards and the planner stay here
    worker_backend: str = setting("local", choices=BACKENDS)
    ray_address: str = ""  # worker_backend "ray": "" a Ray instance here, "auto" this machine's
    # cluster, or "host:port"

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
                   else {})}
