"""Response cache keyed by (backend, model, prompt): in memory, optionally shared on disk."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


def cache_key(backend: str, model: str, prompt: str) -> str:
    return hashlib.sha256(f"{backend}\x00{model}\x00{prompt}".encode()).hexdigest()


class ResponseCache:
    """Maps a key to a stored reply (a JSON-able dict).

    With a path, entries are shared between processes: writes take an exclusive lock on
    `<path>.lock`, merge with what is on disk, and replace the file atomically; a miss in memory
    re-reads the file in case another process has answered that prompt meanwhile."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path else None
        self._memory: dict[str, dict] = {}
        self._disk_stamp: tuple[int, int] | None = None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._reload()

    def __len__(self) -> int:
        return len(self._memory)

    def get(self, key: str) -> dict | None:
        if key not in self._memory and self.path is not None:
            self._reload()
        return self._memory.get(key)

    def put(self, key: str, value: dict) -> None:
        self._memory[key] = value
        if self.path is None:
            return
        with self._locked():
            merged = {**self._read(), **self._memory}
            fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.")
            with os.fdopen(fd, "w") as f:
                json.dump(merged, f)
            os.replace(tmp, self.path)
            self._memory = merged
            self._disk_stamp = self._stamp()

    @contextmanager
    def _locked(self):
        assert self.path is not None
        with open(self.path.with_name(self.path.name + ".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def _stamp(self) -> tuple[int, int] | None:
        try:
            st = self.path.stat()  # type: ignore[union-attr]
        except FileNotFoundError:
            return None
        return (st.st_mtime_ns, st.st_size)

    def _read(self) -> dict[str, dict]:
        try:
            return json.loads(self.path.read_text())  # type: ignore[union-attr]
        except FileNotFoundError:
            return {}
        except json.JSONDecodeError as err:
            raise ValueError(f"planner cache file {self.path} is not valid JSON ({err}); "
                             "delete it to start a new cache") from err

    def _reload(self) -> None:
        stamp = self._stamp()
        if stamp is not None and stamp != self._disk_stamp:
            self._memory.update(self._read())
            self._disk_stamp = stamp
