"""Offscreen cameras: head depth (collision geometry) and RGB views (visual meshes)."""

from __future__ import annotations

import atexit
import importlib.util
import weakref

import mujoco
import numpy as np

# Geom groups: robosuite puts robot collision geoms in 0 and visual meshes in 1; the kitchen uses
# 2 for geoms that are both and 3 for decoration (see assets/kitchen.xml).
DEPTH_GROUPS = (0, 2)
RGB_GROUPS = (1, 2, 3)


# Every renderer made here, closed at exit while the EGL bindings still exist: left to the
# garbage collector at interpreter shutdown, each one printed ~8 lines of "Exception ignored in
# Renderer.__del__ ... 'NoneType' object has no attribute 'eglGetCurrentContext'".
# The hook is registered after the first context exists, so that it runs before mujoco.egl's
# own exit hook (atexit runs last-registered first), which terminates the EGL display.
_LIVE_RENDERERS: weakref.WeakSet = weakref.WeakSet()
_exit_hook_registered = False


def _close_live_renderers() -> None:
    for renderer in list(_LIVE_RENDERERS):
        try:
            renderer.close()
        except Exception:  # noqa: BLE001 (a context the driver already dropped: nothing to free)
            pass


def _track(renderer: mujoco.Renderer) -> None:
    global _exit_hook_registered
    _LIVE_RENDERERS.add(renderer)
    if not _exit_hook_registered:
        atexit.register(_close_live_renderers)
        _exit_hook_registered = True


def _load_triton_first() -> None:
    """Imports triton (torch's GPU compiler, pulled in later by transformers/peft) before the
    first OpenGL context: Mesa's software renderer and triton each load their own LLVM, and
    loading triton's second segfaults the process (seen here with Mesa llvmpipe + triton 3.8)."""
    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


def _renderer(model: mujoco.MjModel, height: int, width: int,
              samples: int | None = None) -> mujoco.Renderer:
    """A renderer whose offscreen buffer is `width` x `height` (with `samples` MSAA samples,
    None: the model's): the context is sized from the model's visual settings when it is
    made, and the scene asks for 1280 x 1280 with 4 samples (for videos), which on the
    software rasteriser costs a depth frame ~20 % of its time and tens of MB per env."""
    _load_triton_first()
    vis = model.vis
    saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples)
    vis.global_.offwidth, vis.global_.offheight = width, height
    if samples is not None:
        vis.quality.offsamples = samples
    try:
        renderer = mujoco.Renderer(model, height, width)
        _track(renderer)
        return renderer
    except mujoco.FatalError as err:
        raise RuntimeError(
            f"MuJoCo could not open an OpenGL context ({err}); on a headless machine set "
            "MUJOCO_GL=egl (or osmesa) before anything imports mujoco") from err
    finally:
        vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples = saved


def _scene_option(groups: tuple[int, ...]) -> mujoco.MjvOption:
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    for g in groups:
        option.geomgroup[g] = 1
    option.sitegroup[:] = 0
    return option


class DepthCamera:
    """Renders normalised depth (H, W, 1) float32 in [0, 1] from one named camera."""

    def __init__(self, model: mujoco.MjModel, camera: str, size: int, depth_max: float) -> None:
        # Depth needs no anti-aliasing (the same frames without it, checked in the tests).
        self._renderer = _renderer(model, size, size, samples=0)
        self._renderer.enable_depth_rendering()
        self._camera = model.camera(camera).id
        self._option = _scene_option(DEPTH_GROUPS)
        self._scale = 1.0 / depth_max
        self._depth_max = depth_max

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._camera, scene_option=self._option)
        depth = self._renderer.render()  # (H, W) metres
        np.clip(depth, 0.0, self._depth_max, out=depth)
        depth *= self._scale
        return depth[..., None]

    def close(self) -> None:
        self._renderer.close()


class RGBCamera:
    """Renders uint8 RGB (H, W, 3) frames with visual meshes from a named camera."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int) -> None:
        self._renderer = _renderer(model, height, width)
        self._option = _scene_option(RGB_GROUPS)

    def render(self, data: mujoco.MjData, camera: str | int) -> np.ndarray:
        self._renderer.update_scene(data, camera=camera, scene_option=self._option)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0  # the room hides it
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()
