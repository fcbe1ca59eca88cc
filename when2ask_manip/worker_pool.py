"""Objects that live in worker processes, called in batches: the rollout engine's env side."""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

# Threads of each worker's numerical libraries: a worker steps physics and renders; its BLAS
# must not compete with the main process's batched forward for the same cores.
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
# Mesa's software rasteriser (llvmpipe) starts one thread per core by default; for the small
# depth frames here its own threads cost more than they save and take cores from the rest.
RENDER_THREAD_VAR = "LP_NUM_THREADS"


class WorkerError(RuntimeError):
    """A slot's object raised, or its worker process died; names the slot and what it ran."""

    def __init__(self, slot: int, message: str) -> None:
        super().__init__(message)
        self.slot = slot


def _serve(conn, factory: Callable[[int], Any], slots: list[int], threads: int) -> None:
    for var in THREAD_VARS:
        os.environ[var] = str(threads)
    os.environ.setdefault(RENDER_THREAD_VAR, "0")
    try:
        import torch

        torch.set_num_threads(threads)
    except ImportError:  # pragma: no cover - torch is a dependency, but the pool needs none
        pass
    objects: dict[int, Any] = {}
    try:
        for s in slots:
            objects[s] = factory(s)
        conn.send(("ready", None))
    except BaseException as err:  # noqa: BLE001 - reported to the parent, which raises
        conn.send(("error", (slots[len(objects)] if len(objects) < len(slots) else -1,
                             f"{type(err).__name__}: {err}\n{traceback.format_exc()}")))
        return
    while True:
        try:
            cmd, payload = conn.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "close":
            for obj in objects.values():
                close = getattr(obj, "close", None)
                if close is not None:
                    close()
            conn.send(("closed", None))
            break
        out: dict[int, Any] = {}
        try:
            for s, args in payload.items():
                out[s] = getattr(objects[s], cmd)(*args)
        except BaseException as err:  # noqa: BLE001
            conn.send(("error", (s, f"{type(err).__name__}: {err}\n{traceback.format_exc()}")))
            continue
        conn.send(("ok", out))


@dataclass
class Ticket:
    """A call in flight (WorkerPool.submit): the workers that owe an answer, and the
    results received (in-process slots: all of them at once)."""

    method: str
    workers: list[int] = field(default_factory=list)
    done: dict[int, Any] = field(default_factory=dict)
    refs: dict[int, Any] = field(default_factory=dict)  # the ray backend's: {worker: ObjectRef}


@dataclass(frozen=True)
class SlotFactory:
    """The one slot factory: builds slot k in its worker as `cls(*args)`, or `cls(*args, k)`
    with `pass_slot`. Picklable when `cls` (a module-level class) and `args` are: the
    forkserver pickles it into each worker."""

    cls: type
    args: tuple = ()
    pass_slot: bool = False

    def __call__(self, slot: int) -> Any:
        return self.cls(*self.args, slot) if self.pass_slot else self.cls(*self.args)


class WorkerPool:
    """`n_slots` objects built by `factory(slot)` in `n_workers` processes (slots dealt out
    in contiguous blocks); `call(method, {slot: args})` runs `obj.method(*args)` on those
    slots, each worker its own in order, all workers at once, and returns {slot: result}.

    n_workers 0 keeps the objects in this process (for debugging, profiling and tests).
    A slot that raises, or a worker that dies, raises WorkerError naming the slot; the pool
    then shuts down, so that nothing waits on a broken worker."""

    def __init__(self, factory: Callable[[int], Any], n_slots: int, n_workers: int,
                 threads_per_worker: int = 1, start_method: str = "forkserver") -> None:
        for name, value, low in (("n_slots", n_slots, 1), ("n_workers", n_workers, 0),
                                 ("threads_per_worker", threads_per_worker, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name}={value!r} is not allowed; it must be an int >= {low}")
        self.n_slots = n_slots
        self.n_workers = min(n_workers, n_slots)
        self._local: dict[int, Any] | None = None
        self._conns: list = []
        self._procs: list = []
        self._owner: dict[int, int] = {}
        self._pending: list[Ticket] = []  # submitted, not yet collected, oldest first
        self.closed = False
        if self.n_workers == 0:
            self._local = {s: factory(s) for s in range(n_slots)}
            return
        ctx = mp.get_context(start_method)
        blocks = [list(b) for b in split_blocks(range(n_slots), self.n_workers)]
        for w, block in enumerate(blocks):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(child, factory, block, threads_per_worker),
                               daemon=True, name=f"when2ask-worker-{w}")
            proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
            for s in block:
                self._owner[s] = w
        for w in range(self.n_workers):
            self._receive(w, "start")

    def call(self, method: str, args: dict[int, Sequence[Any]]) -> dict[int, Any]:
        """Runs `method` on the given slots; returns {slot: result} for exactly those slots."""
        return self.collect(self.submit(method, args))

    def submit(self, method: str, args: dict[int, Sequence[Any]]) -> Ticket:
        """Starts `method` on the given slots and returns at once (in-process slots run now);
        collect(ticket) waits for the results. While the workers run it, this process is
        free: the engine computes another lane group's actions then. Tickets are collected
        in the order they were submitted (each worker answers its commands in order)."""
        if self.closed:
            raise RuntimeError("the worker pool is closed")
        bad = [s for s in args if not 0 <= s < self.n_slots]
        if bad:
            raise ValueError(f"slots {bad} do not exist; the pool has 0-{self.n_slots - 1}")
        ticket = Ticket(method)
        self._pending.append(ticket)
        if self._local is not None:
            for s, a in args.items():
                try:
                    ticket.done[s] = getattr(self._local[s], method)(*a)
                except Exception as err:
                    self._pending.remove(ticket)
                    raise WorkerError(s, f"slot {s}: {method} raised {type(err).__name__}: "
                                         f"{err}") from err
            return ticket
        per_worker: dict[int, dict[int, Sequence[Any]]] = {}
        for s, a in args.items():
            per_worker.setdefault(self._owner[s], {})[s] = tuple(a)
        for w, payload in per_worker.items():
            try:
                self._conns[w].send((method, payload))
            except (BrokenPipeError, OSError):
                self._fail(next(iter(payload)), f"worker {w} is gone (exit code "
                                                f"{self._procs[w].exitcode}) before {method}")
            ticket.workers.append(w)
        return ticket

    def collect(self, ticket: Ticket) -> dict[int, Any]:
        """The results of a submitted call: {slot: result}."""
        if not self._pending or self._pending[0] is not ticket:
            raise RuntimeError(f"collect({ticket.method!r}) out of order: collect the "
                               "calls in the order they were submitted")
        self._pending.pop(0)
        for w in ticket.workers:
            ticket.done.update(self._receive(w, ticket.method))
        return ticket.done

    def owner(self, slot: int) -> int:
        """The worker process that holds `slot` (0 for every slot of an in-process pool)."""
        return self._owner.get(slot, 0)

    def call_all(self, method: str, *args: Any) -> list[Any]:
        """`method(*args)` on every slot; results in slot order."""
        out = self.call(method, {s: args for s in range(self.n_slots)})
        return [out[s] for s in range(self.n_slots)]

    def _receive(self, w: int, method: str) -> Any:
        conn, proc = self._conns[w], self._procs[w]
        first = min(s for s, o in self._owner.items() if o == w)
        while not conn.poll(1.0):
            if not proc.is_alive():
                self._fail(first, f"worker {w} (slots from {first}) died with exit code "
                                  f"{proc.exitcode} during {method}")
        try:
            status, payload = conn.recv()
        except (EOFError, OSError):
            proc.join(timeout=5.0)  # reap it, so that the report carries its exit code
            self._fail(first, f"worker {w} (slots from {first}) died with exit code "
                              f"{proc.exitcode} during {method}")
        if status == "error":
            slot, text = payload
            self._fail(slot if slot >= 0 else first, f"slot {slot}: {method} raised {text}")
        return payload

    def _fail(self, slot: int, message: str) -> None:
        self.close(graceful=False)
        raise WorkerError(slot, message)

    def close(self, graceful: bool = True) -> None:
        """Closes every object and stops the workers (at once when not graceful)."""
        if self.closed:
            return
        self.closed = True
        if self._local is not None:
            for obj in self._local.values():
                close = getattr(obj, "close", None)
                if close is not None:
                    close()
            return
        for conn, proc in zip(self._conns, self._procs, strict=True):
            if graceful and proc.is_alive():
                try:
                    conn.send(("close", None))
                    if conn.poll(10.0):
                        conn.recv()
                except (BrokenPipeError, EOFError, OSError):
                    pass
            proc.join(timeout=5.0 if graceful else 0.1)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5.0)
            conn.close()

    def __del__(self) -> None:
        try:
            self.close(graceful=False)
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def split_blocks(items: range, parts: int) -> list[range]:
    """Contiguous blocks of nearly equal size."""
    n = len(items)
    bounds = [round(k * n / parts) for k in range(parts + 1)]
    return [items[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


BACKENDS = ("local", "ray")  # EngineConfig.backend: this machine's processes, or Ray actors


def make_pool(factory: Callable[[int], Any], n_slots: int, n_workers: int,
              threads_per_worker: int = 1, backend: str = "local", ray_address: str = ""):
    """The engine's worker pool on its backend: WorkerPool (processes here) or, with
    backend "ray", ray_pool.RayWorkerPool (Ray actors; `ray_address` as ray_pool.connect)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is not allowed; use one of {BACKENDS}")
    if backend == "local":
        return WorkerPool(factory, n_slots, n_workers, threads_per_worker=threads_per_worker)
    from when2ask_manip.ray_pool import RayWorkerPool

    return RayWorkerPool(factory, n_slots, n_workers, threads_per_worker=threads_per_worker,
                         address=ray_address)
