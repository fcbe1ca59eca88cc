"""Shared fixtures: small, fast env configurations."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from when2ask_manip.env import PickPlaceEnv  # noqa: E402


@pytest.fixture
def small_env():
    """A test-split env with a 64x64 depth camera (fast to render)."""
    env = PickPlaceEnv(split="test", depth_size=64)
    yield env
    env.close()


@pytest.fixture
def physics_env():
    """A test-split env without the camera, for expert-driven tests."""
    env = PickPlaceEnv(split="test", use_depth=False)
    yield env
    env.close()
