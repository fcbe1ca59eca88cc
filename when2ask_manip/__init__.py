"""when2ask-manip: a mobile-manipulation Pick&Place benchmark on MuJoCo for When2Ask."""

from __future__ import annotations

import os

# Headless machines have no display for GLFW; EGL renders offscreen. Must precede `import mujoco`.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"

ENV_ID = "When2Ask/PickPlace-v0"


def register_envs() -> None:
    """Registers the benchmark's environments with Gymnasium (idempotent)."""
    import gymnasium

    from when2ask_manip.minigrid.names import register_minigrid

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="when2ask_manip.env:PickPlaceEnv")
    register_minigrid()  # the paper's five MiniGrid rooms (When2Ask/MiniGrid-*-v0)


register_envs()

__all__ = ["ENV_ID", "register_envs", "__version__"]
