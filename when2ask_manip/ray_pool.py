"""The worker pool on Ray: each worker a Ray actor holding its block of slots (the engine's
"ray" backend; `pip install -e ".[ray]"`)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from when2ask_manip.worker_pool import (
    RENDER_THREAD_VAR,
    THREAD_VARS,
    PoolBase,
    Ticket,
    build_slots,
    close_slots,
    limit_threads,
    run_slots,
    split_blocks,
)


def ray_module():
    """The ray package, or an ImportError that says how to install it."""
    try:
        import ray
    except ImportError as err:
        raise ImportError("the engine's 'ray' backend needs Ray: pip install -e \".[ray]\" "
                          "(or pip install ray); backend 'local' needs nothing") from err
    return ray


def connect(address: str = "") -> Any:
    """ray.init once per process: `address` "" starts (or joins) a Ray instance on this
    machine, "auto" joins the cluster this machine belongs to, "host:port" a given one."""
    ray = ray_module()
    if not ray.is_initialized():
        kwargs = {"address": address} if address else {}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
    return ray


class SlotHost:
    """One Ray actor: the objects of its block of slots, called as WorkerPool's workers are
    (worker_pool.run_slots: each slot's method in slot order; an error as ("error", ...))."""

    def __init__(self, factory: Callable[[int], Any], slots: list[int], threads: int) -> None:
        limit_threads(threads)  # (the actor's env vars are set by its runtime_env already)
        self.objects, self.error = build_slots(factory, slots)

    def ready(self) -> tuple[str, Any]:
        return ("error", self.error) if self.error else ("ready", os.getpid())

    def run(self, method: str, payload: dict[int, Sequence[Any]]) -> tuple[str, Any]:
        return run_slots(self.objects, method, payload)

    def close(self) -> None:
        close_slots(self.objects)


class RayWorkerPool(PoolBase):
    """WorkerPool's interface (call, submit, collect, call_all, owner, close) with each
    worker a Ray actor on any node of the cluster: the same slots dealt in the same
    contiguous blocks, so the same seeds give the same results as the local pool. Actors
    are spread over the nodes (`SPREAD`), `cpus_per_worker` CPUs each. A slot that raises,
    or an actor that dies, raises WorkerError naming the slot, and the pool shuts down."""

    def __init__(self, factory: Callable[[int], Any], n_slots: int, n_workers: int,
                 threads_per_worker: int = 1, address: str = "",
                 cpus_per_worker: float = 1.0) -> None:
        for name, value, low in (("n_slots", n_slots, 1), ("n_workers", n_workers, 1),
                                 ("threads_per_worker", threads_per_worker, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name}={value!r} is not allowed; it must be an int >= {low} "
                                 "(the ray backend has no in-process mode: use workers >= 1)")
        ray = self._ray = connect(address)
        self.n_slots, self.n_workers = n_slots, min(n_workers, n_slots)
        self.closed = False
        self._pending: list[Ticket] = []
        self._owner: dict[int, int] = {}
        env_vars = {var: str(threads_per_worker) for var in THREAD_VARS}
        env_vars[RENDER_THREAD_VAR] = os.environ.get(RENDER_THREAD_VAR, "0")
        if "MUJOCO_GL" in os.environ:  # headless rendering in the actors as here
            env_vars["MUJOCO_GL"] = os.environ["MUJOCO_GL"]
        host = ray.remote(SlotHost).options(num_cpus=cpus_per_worker,
                                            scheduling_strategy="SPREAD",
                                            runtime_env={"env_vars": env_vars})
        self._actors = []
        for w, block in enumerate(split_blocks(range(n_slots), self.n_workers)):
            self._actors.append(host.remote(factory, list(block), threads_per_worker))
            for s in block:
                self._owner[s] = w
        for w, actor in enumerate(self._actors):
            self._answer(self._get(w, actor.ready.remote(), "start"), "start")

    def submit(self, method: str, args: dict[int, Sequence[Any]]) -> Ticket:
        """Starts `method` on the given slots and returns at once; collect(ticket) waits."""
        ticket = self._open(method, args)
        ticket.refs = {w: self._actors[w].run.remote(method, payload)
                       for w, payload in self._per_worker(args).items()}
        ticket.workers = list(ticket.refs)
        return ticket

    def collect(self, ticket: Ticket) -> dict[int, Any]:
        """The results of a submitted call: {slot: result}, in submission order."""
        self._take(ticket)
        for w, ref in ticket.refs.items():
            ticket.done.update(self._answer(self._get(w, ref, ticket.method), ticket.method))
        return ticket.done

    def _get(self, w: int, ref, method: str) -> Any:
        try:
            return self._ray.get(ref)
        except self._ray.exceptions.RayError as err:  # the actor died or could not start
            self._fail(self._first(w), f"worker {w} (slots from {self._first(w)}) died "
                                       f"during {method}: {type(err).__name__}: {err}")

    def close(self, graceful: bool = True) -> None:
        """Closes every object and ends the actors (at once when not graceful)."""
        if self.closed:
            return
        self.closed = True
        if graceful:
            try:
                self._ray.get([a.close.remote() for a in self._actors], timeout=30)
            except Exception:  # noqa: BLE001 - a dead actor has nothing left to close
                pass
        for actor in self._actors:
            try:
                self._ray.kill(actor)
            except Exception:  # noqa: BLE001
                pass
