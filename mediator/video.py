"""Headless video recording of episodes, with an optional text overlay per frame."""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np


def overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """Draws lines of text in the top-left corner of an RGB frame (returns a copy)."""
    out = np.ascontiguousarray(frame).copy()
    for k, text in enumerate(lines):
        org = (10, 26 + 24 * k)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.65, (0, 0, 0), 4, cv2.LINE_AA)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.65, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return out


def write_mp4(path: Path, frames: list[np.ndarray], fps: int) -> Path:
    """Encodes RGB frames as H.264 mp4 via imageio-ffmpeg (written to a temp name, then moved)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7,
                            macro_block_size=8) as writer:
        for frame in frames:
            writer.append_data(frame)
    tmp.replace(path)
    return path
