"""Atomic file writes (temp file in the same folder, then rename): results and checkpoints."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def write_atomic(path: Path, write: Callable[[str], None], suffix: str = ".tmp") -> None:
    """Calls write(tmp_path), then renames the temp file over `path`; nothing half-written
    is ever left at `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path: Path, payload: object) -> None:
    """Writes JSON (indented, trailing newline) atomically."""
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(payload, f, indent=1)
            f.write("\n")

    write_atomic(path, write)


def torch_save_atomic(path: Path, payload: object) -> None:
    """torch.save atomically."""
    import torch

    write_atomic(path, lambda tmp: torch.save(payload, tmp))
