"""Reads a self-describing checkpoint: one clear error for a missing, unreadable or foreign file."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import torch


def read_checkpoint(path: Path, kind: str, format_version: int, what: str) -> dict:
    """The payload dict of a `kind` checkpoint at `path` (torch.load, weights_only). A missing
    file is a FileNotFoundError; an empty, truncated or random file, or one of another kind or
    version, a ValueError naming the file, what it holds and what was expected."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} checkpoint {path} does not exist"
                                + (" (it is a directory)" if path.is_dir() else ""))
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, pickle.UnpicklingError, zipfile.BadZipFile,
            ValueError, KeyError) as err:
        size = path.stat().st_size
        raise ValueError(f"{path} ({size} bytes) is not a readable {what} checkpoint "
                         f"({type(err).__name__}: {(str(err).splitlines() or [''])[0][:120]}); "
                         "it may be truncated or another kind of file") from err
    if not isinstance(payload, dict):
        raise ValueError(f"{path} holds a {type(payload).__name__}, not a {what} checkpoint "
                         f"(a dict with kind={kind!r})")
    if payload.get("kind") != kind or payload.get("format_version") != format_version:
        raise ValueError(f"{path} is not a {what} checkpoint (kind={payload.get('kind')!r}, "
                         f"format_version={payload.get('format_version')!r}; expected "
                         f"{kind!r}, {format_version})")
    return payload
