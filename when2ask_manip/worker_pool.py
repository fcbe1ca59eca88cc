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


def limit_threads(threads: int) -> None:
    """A worker's numerical libraries to `threads` threads each (Mesa's rasteriser to its
    single-threaded path unless set), before they start any."""
    for var in THREAD_VARS:
        os.environ[var] = str(threads)
    os.environ.setdefault(RENDER_THREAD_VAR, "0")
    try:
        import torch

        torch.set_num_threads(threads)
    except ImportError:  # pragma: no cover - torch is a dependency, but the pool needs none
        pass


def _error_text(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}\n{traceback.format_exc()}"


def build_slots(factory: Callable[[int], Any], slots: list[int]
                ) -> tuple[dict[int, Any], tuple[int, str] | None]:
    """A worker's objects, and (the slot that failed, what it raised) or None."""
    objects: dict[int, Any] = {}
    try:
        for s in slots:
            objects[s] = factory(s)
    except BaseException as err:  # noqa: BLE001 - reported to the pool, which raises
        return objects, (slots[len(objects)], _error_text(err))
    return objects, None


def run_slots(objects: dict[int, Any], method: str, payload: dict[int, Sequence[Any]]
              ) -> tuple[str, Any]:
    """("ok", {slot: obj.method(*args)}) in slot order, or ("error", (slot, what it raised))
    at the first slot that raises: a worker's answer to one call, whatever carries it."""
    out: dict[int, Any] = {}
    for s, args in payload.items():
        try:
            out[s] = getattr(objects[s], method)(*args)
        except BaseException as err:  # noqa: BLE001 - the pool raises WorkerError
            return "error", (s, _error_text(err))
    return "ok", out


def close_slots(objects: dict[int, Any]) -> None:
    for obj in objects.values():
        close = getattr(obj, "close", None)
        if close is not None:
            close()


def _serve(conn, factory: Callable[[int], Any], slots: list[int], threads: int) -> None:
    limit_threads(threads)
    objects, error = build_slots(factory, slots)
    conn.send(("error", error) if error else ("ready", None))
    if error:
        return
    while True:
        try:
            cmd, payload = conn.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "close":
            close_slots(objects)
            conn.send(("closed", None))
            break
        conn.send(run_slots(objects, cmd, payload))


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


class PoolBase:
    """What both backends' pools share: tickets collected in submission order, the checks
    of a call, the per-worker split of its slots, and shutting down on a failure."""

    n_slots: int
    closed: bool
    _owner: dict[int, int]
    _pending: list[Ticket]

    def call(self, method: str, args: dict[int, Sequence[Any]]) -> dict[int, Any]:
        """Runs `method` on the given slots; returns {slot: result} for exactly those slots."""
        return self.collect(self.submit(method, args))

    def call_all(self, method: str, *args: Any) -> list[Any]:
        """`method(*args)` on every slot; results in slot order."""
        out = self.call(method, {s: args for s in range(self.n_slots)})
        return [out[s] for s in range(self.n_slots)]

    def owner(self, slot: int) -> int:
        """The worker that holds `slot` (0 for every slot of an in-process pool)."""
        return self._owner.get(slot, 0)

    def submit(self, method: str, args: dict[int, Sequence[Any]]) -> Ticket:
        raise NotImplementedError

    def collect(self, ticket: Ticket) -> dict[int, Any]:
        raise NotImplementedError

    def close(self, graceful: bool = True) -> None:
        raise NotImplementedError

    def _open(self, method: str, args: dict[int, Sequence[Any]]) -> Ticket:
        """A new ticket for a call, after checking the pool is open and the slots exist."""
        if self.closed:
            raise RuntimeError("the worker pool is closed")
        bad = [s for s in args if not 0 <= s < self.n_slots]
        if bad:
            raise ValueError(f"slots {bad} do not exist; the pool has 0-{self.n_slots - 1}")
        ticket = Ticket(method)
        self._pending.append(ticket)
        return ticket

    def _take(self, ticket: Ticket) -> None:
        """Removes the oldest pending ticket, which must be `ticket`."""
        if not self._pending or self._pending[0] is not ticket:
            raise RuntimeError(f"collect({ticket.method!r}) out of order: collect the "
                               "calls in the order they were submitted")
        self._pending.pop(0)

    def _per_worker(self, args: dict[int, Sequence[Any]]) -> dict[int, dict[int, tuple]]:
        per_worker: dict[int, dict[int, tuple]] = {}
        for s, a in args.items():
            per_worker.setdefault(self._owner[s], {})[s] = tuple(a)
        return per_worker

    def _first(self, w: int) -> int:
        """Worker w's first slot (how a failure of the whole worker is named)."""
        return min(s for s, o in self._owner.items() if o == w)

    def _answer(self, reply: tuple[str, Any], method: str) -> Any:
        """A worker's reply (run_slots'): its payload, or WorkerError naming the slot."""
        status, payload = reply
        if status == "error":
            slot, text = payload
            self._fail(slot, f"slot {slot}: {method} raised {text}")
        return payload

    def _fail(self, slot: int, message: str) -> None:
        self.close(graceful=False)
        raise WorkerError(slot, message)


class WorkerPool(PoolBase):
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

    def submit(self, method: str, args: dict[int, Sequence[Any]]) -> Ticket:
        """Starts `method` on the given slots and returns at once (in-process slots run now);
        collect(ticket) waits for the results. While the workers run it, this process is
        free: the engine computes another lane group's actions then. Tickets are collected
        in the order they were submitted (each worker answers its commands in order)."""
        ticket = self._open(method, args)
        if self._local is not None:
            for s, a in args.items():
                try:
                    ticket.done[s] = getattr(self._local[s], method)(*a)
                except Exception as err:
                    self._pending.remove(ticket)
                    raise WorkerError(s, f"slot {s}: {method} raised {type(err).__name__}: "
                                         f"{err}") from err
            return ticket
        for w, payload in self._per_worker(args).items():
            try:
                self._conns[w].send((method, payload))
            except (BrokenPipeError, OSError):
                self._fail(next(iter(payload)), f"worker {w} is gone (exit code "
                                                f"{self._procs[w].exitcode}) before {method}")
            ticket.workers.append(w)
        return ticket

    def collect(self, ticket: Ticket) -> dict[int, Any]:
        """The results of a submitted call: {slot: result}."""
        self._take(ticket)
        for w in ticket.workers:
            ticket.done.update(self._receive(w, ticket.method))
        return ticket.done

    def _receive(self, w: int, method: str) -> Any:
        conn, proc = self._conns[w], self._procs[w]
        first = self._first(w)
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
        return self._answer((status, payload), method)

    def close(self, graceful: bool = True) -> None:
        """Closes every object and stops the workers (at once when not graceful)."""
        if self.closed:
            return
        self.closed = True
        if self._local is not None:
            close_slots(self._local)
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
