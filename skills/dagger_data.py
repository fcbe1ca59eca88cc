"""DAgger data on disk: each round's (T, columns) arrays in their own file, written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from when2ask_manip.atomic import write_atomic


def save_round_data(path: Path, data: dict[str, np.ndarray]) -> None:
    write_atomic(path, lambda tmp: np.savez(open(tmp, "wb"), **data), suffix=".npz")


def round_data_path(out: Path, k: int) -> Path:
    """Round k's own DAgger data. Keyed by round and replaced, never appended: a round that
    was interrupted before its checkpoint is collected again into the same file."""
    return out / "dagger_data" / f"round_{k:02d}.npz"


def load_dagger_data(out: Path, rounds: int) -> dict[str, np.ndarray]:
    """Rounds 0 .. rounds - 1's data, as (T, columns) arrays side by side."""
    parts = []
    for k in range(rounds):
        path = round_data_path(out, k)
        if not path.exists():
            raise FileNotFoundError(f"{path}: round {k}'s DAgger data is missing from the run "
                                    f"folder {out}; it holds rounds up to {rounds - 1}")
        with np.load(path) as saved:
            parts.append({key: saved[key] for key in saved.files})
    return {key: np.concatenate([p[key] for p in parts], 1) for key in parts[0]}
