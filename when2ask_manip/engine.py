"""The rollout engine's settings, one home for every command that runs it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EngineConfig:
    """How the rollout engine runs: envs, worker processes and threads."""

    num_envs: int = 8  # envs stepped together, the learned skills batched over them
    workers: int = 2  # worker processes holding the envs (2 for 2 cores; 0: in this process)
    torch_threads: int = 2  # torch threads of the main process (the batched forwards)
    worker_threads: int = 1  # BLAS / torch threads of each worker

    def __post_init__(self) -> None:
        for name, low in (("num_envs", 1), ("workers", 0), ("torch_threads", 1),
                          ("worker_threads", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name}={value!r} is not allowed; it must be an int >= {low}")

    def to_dict(self) -> dict:
        return {"num_envs": self.num_envs, "workers": self.workers,
                "torch_threads": self.torch_threads, "worker_threads": self.worker_threads}
