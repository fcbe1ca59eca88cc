"""Configuration of PickPlaceEnv, validated at construction."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from when2ask_manip.specs import SPLIT_SIZES, SPLITS

RENDER_MODES = (None, "rgb_array")
DEPTH_DTYPES = ("float32", "uint8")
# Open-closed ranges of the numeric fields: outside them the robot freezes (no substeps), the
# depth image goes constant, or the controller overflows, without any error.
_RANGES = {
    "control_hz": (0.0, 1000.0),
    "physics_timestep": (0.0, 0.05),
    "depth_max": (0.1, 100.0),
    "head_camera_fovy": (0.0, 179.0),
    "head_camera_pitch": (-math.pi / 2, math.pi / 2),
    "max_base_speed": (0.0, 10.0),
    "max_yaw_rate": (0.0, 20.0),
    "max_joint_delta": (0.0, 1.0),
}


@dataclass(frozen=True)
class PickPlaceConfig:
    """Every knob of the Pick&Place task; `gymnasium.make` takes these as keyword arguments."""

    depth_size: int = 256  # head depth image side in pixels (the paper's 256)
    use_depth: bool = True  # render the head depth camera; False drops "depth" from observations
    # "float32": depth in [0, 1]; "uint8": the same times 255, rounded, so that stock SB3
    # image policies (MultiInputPolicy / CnnPolicy) see an image and use a CNN on it
    depth_dtype: str = "float32"
    split: str = "train"  # episode spec split: "train" (1,000 specs) or "test" (100 held out)
    spec_index: int | None = None  # fixed spec; None draws one per reset from the reset seed
    grasp_assist: bool = True  # attach the apple when the closed fingers hold it (magic grasp)
    render_mode: str | None = None  # None or "rgb_array" (third-person RGB with visual meshes)
    render_width: int = 640  # RGB frame width
    render_height: int = 480  # RGB frame height
    max_episode_steps: int = 1500  # horizon in control steps (75 s at 20 Hz); then truncation
    control_hz: float = 20.0  # control (action) frequency
    physics_timestep: float = 0.005  # MuJoCo timestep; control_hz * timestep must divide 1
    depth_max: float = 10.0  # depth is clipped to [0, depth_max] m then divided by it
    head_camera_fovy: float = 90.0  # vertical field of view of the head camera (degrees)
    head_camera_pitch: float = 0.5  # downward tilt of the head camera (rad)
    max_base_speed: float = 0.6  # m/s at |action| = 1 (forward and lateral)
    max_yaw_rate: float = 1.2  # rad/s at |action| = 1
    max_joint_delta: float = 0.06  # rad per control step at |action| = 1

    def __post_init__(self) -> None:
        for name in ("depth_size", "render_width", "render_height", "max_episode_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ValueError(f"{name}={value!r} is not allowed; it must be a positive int")
        if self.split not in SPLITS:
            raise ValueError(f"split={self.split!r} is not allowed; use one of {SPLITS}")
        n = SPLIT_SIZES[self.split]
        if self.spec_index is not None and (
                isinstance(self.spec_index, bool) or not isinstance(self.spec_index, int)
                or not 0 <= self.spec_index < n):
            raise ValueError(f"spec_index={self.spec_index!r} is not allowed for split "
                             f"{self.split!r}; use None or an int in [0, {n - 1}]")
        if self.depth_dtype not in DEPTH_DTYPES:
            raise ValueError(f"depth_dtype={self.depth_dtype!r} is not allowed; use one of "
                             f"{DEPTH_DTYPES}")
        if self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={self.render_mode!r} is not allowed; "
                             f"use one of {RENDER_MODES}")
        for name in ("use_depth", "grasp_assist"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}={getattr(self, name)!r} is not allowed; it must be "
                                 "True or False")
        for name, (low, high) in _RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or not low < value <= high:
                raise ValueError(f"{name}={value!r} is not allowed; it must be a number in "
                                 f"({low:g}, {high:g}]")
        substeps = 1.0 / (self.control_hz * self.physics_timestep)
        if abs(substeps - round(substeps)) > 1e-6:
            raise ValueError(f"physics_timestep={self.physics_timestep!r} does not divide the "
                             f"control period 1/{self.control_hz:g} s into whole substeps")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(1.0 / (self.control_hz * self.physics_timestep)))

    @classmethod
    def from_kwargs(cls, **kwargs: object) -> PickPlaceConfig:
        """Builds a config, naming any unknown keyword and listing the allowed ones."""
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - allowed)
        if unknown:
            raise ValueError(f"unknown PickPlaceEnv option(s) {unknown}; "
                             f"allowed: {sorted(allowed)}")
        return cls(**kwargs)  # type: ignore[arg-type]
