"""Response cache keyed by (backend, model, prompt): in memory, optionally shared on disk."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
import time
import warnings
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
        """The entries on disk. A file that is not a JSON object is set aside (renamed, with a
        warning naming both files) and the cache starts afresh; entries that are not
        {str: dict} are dropped with a warning. A bad cache is never fatal mid-run."""
        try:
            raw = self.path.read_bytes()  # type: ignore[union-attr]
        except FileNotFoundError:
            return {}
        try:
            data = json.loads(raw)
            problem = None if isinstance(data, dict) else f"a JSON {type(data).__name__}"
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            problem = f"not valid JSON ({err})"
        if problem is not None:
            aside = self.path.with_name(f"{self.path.name}.corrupt-{time.time_ns()}")
            try:
                os.replace(self.path, aside)  # type: ignore[arg-type]
            except FileNotFoundError:
                pass  # another process set it aside first
            warnings.warn(f"planner cache file {self.path} is {problem}, not a JSON object; "
                          f"moved it to {aside} and started a new cache", stacklevel=3)
            return {}
        good = {k: v for k, v in data.items() if isinstance(k, str) and isinstance(v, dict)}
        if len(good) < len(data):
            warnings.warn(f"planner cache file {self.path}: dropped {len(data) - len(good)} "
                          "entries that are not {key: reply object}", stacklevel=3)
        return good

    def _reload(self) -> None:
        stamp = self._stamp()
        if stamp is not None and stamp != self._disk_stamp:
            self._memory.update(self._read())
            self._disk_stamp = stamp
