"""Configuration of PickPlaceEnv, validated at construction."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.specs import SPLIT_SIZES, SPLITS

RENDER_MODES = (None, "rgb_array")
DEPTH_DTYPES = ("float32", "uint8")


@dataclass(frozen=True)
class PickPlaceConfig:
    """Every knob of the Pick&Place task; `gymnasium.make` takes these as keyword arguments.
    The numeric bounds are where the task still works: outside them the robot freezes (no
    substeps), the depth image goes constant, or the controller overflows, without any error."""

    depth_size: int = setting(256, low=1)  # head depth image side in pixels (the paper's 256)
    use_depth: bool = True  # render the head depth camera; False drops "depth" from observations
    # "float32": depth in [0, 1]; "uint8": the same times 255, rounded, so that stock SB3
    # image policies (MultiInputPolicy / CnnPolicy) see an image and use a CNN on it
    depth_dtype: str = setting("float32", choices=DEPTH_DTYPES)
    # episode spec split: "train" (1,000 specs) or "test" (100 held out)
    split: str = setting("train", choices=SPLITS)
    spec_index: int | None = None  # fixed spec; None draws one per reset from the reset seed
    spec_pool: int = setting(0, low=0)  # a drawn spec is one of the split's first N (0: any);
    # training holds the rest out for validation (mediator/validation.py)
    grasp_assist: bool = True  # attach the apple when the closed fingers hold it (magic grasp)
    # None or "rgb_array" (third-person RGB with visual meshes)
    render_mode: str | None = setting(None, choices=RENDER_MODES)
    render_width: int = setting(640, low=1)  # RGB frame width
    render_height: int = setting(480, low=1)  # RGB frame height
    # horizon in control steps (75 s at 20 Hz); then truncation
    max_episode_steps: int = setting(1500, low=1)
    control_hz: float = setting(20.0, above=0, high=1000)  # control (action) frequency
    # MuJoCo timestep; control_hz * timestep must divide 1
    physics_timestep: float = setting(0.005, above=0, high=0.05)
    # depth is clipped to [0, depth_max] m then divided by it
    depth_max: float = setting(10.0, above=0.1, high=100)
    # vertical field of view of the head camera (degrees)
    head_camera_fovy: float = setting(90.0, above=0, high=179)
    # downward tilt of the head camera (rad)
    head_camera_pitch: float = setting(0.5, above=-math.pi / 2, high=math.pi / 2)
    # m/s at |action| = 1 (forward and lateral)
    max_base_speed: float = setting(0.6, above=0, high=10)
    max_yaw_rate: float = setting(1.2, above=0, high=20)  # rad/s at |action| = 1
    # rad per control step at |action| = 1
    max_joint_delta: float = setting(0.06, above=0, high=1)

    def __post_init__(self) -> None:
        check_fields(self)
        n = SPLIT_SIZES[self.split]
        if self.spec_index is not None and not 0 <= self.spec_index < n:
            raise ValueError(f"spec_index={self.spec_index!r} is not allowed for split "
                             f"{self.split!r}; use None or an int in [0, {n - 1}]")
        if self.spec_pool > n:
            raise ValueError(f"spec_pool={self.spec_pool!r} is not allowed for split "
                             f"{self.split!r}; use 0 (any spec) or at most {n}")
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
