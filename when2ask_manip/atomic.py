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


def write_text_atomic(path: Path, text: str) -> None:
    """Writes a text file atomically."""
    write_atomic(path, lambda tmp: Path(tmp).write_text(text))


def torch_save_atomic(path: Path, payload: object) -> None:
    """torch.save atomically."""
    import torch

    write_atomic(path, lambda tmp: torch.save(payload, tmp))


class JsonLines:
    """Appends one JSON record per line as results come in, flushed each time, so that a
    crash or Ctrl-C keeps every finished record (the summary file is written at the end)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w")  # a new run starts a new log

    def __call__(self, record: dict) -> None:
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def episodes_log_path(summary: Path) -> Path:
    """Where a result file's per-episode log goes: results/x.json -> results/x.episodes.jsonl."""
    summary = Path(summary)
    return summary.with_name(f"{summary.stem}.episodes.jsonl")


def save_figure_atomic(fig, path: Path, dpi: int = 100) -> None:
    """Saves a matplotlib figure as PNG atomically and closes it."""
    import matplotlib.pyplot as plt

    try:
        write_atomic(Path(path), lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"),
                     suffix=".png")
    finally:
        plt.close(fig)
