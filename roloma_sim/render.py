"""Headless pictures and videos of a roloma scene with `mujoco.Renderer` (offscreen, CPU is fine).

The GL backend is chosen by MUJOCO_GL when mujoco is first imported: this module sets it to `egl` if
unset and libEGL is found, else to `osmesa`. Import roloma_sim before anything else imports mujoco, or
set MUJOCO_GL yourself. Renderers are always closed explicitly.

Cameras: a free camera described by a dict {distance [m], azimuth [deg], elevation [deg],
lookat_offset [m] (added to the base position) or lookat [m] (absolute)}; defaults from
config/sim.yaml `render.camera` (a 3/4 view from the front left). A camera name from the model also works.
"""
from __future__ import annotations

import os

if "MUJOCO_GL" not in os.environ:  # before the first `import mujoco`, which fixes the GL backend
    import ctypes.util

    os.environ["MUJOCO_GL"] = "egl" if ctypes.util.find_library("EGL") else "osmesa"

import dataclasses
import importlib
import itertools
import time
import warnings
from pathlib import Path
from typing import Iterable

import mujoco
import numpy as np

from roloma_sim.scene import Scene

def _gl_backend() -> str:
    """The GL context class MuJoCo's Renderer will use, e.g. 'mujoco.egl'.

    If mujoco was imported before MUJOCO_GL was set (so it picked GLFW, which needs a display), switch
    its renderer to the MUJOCO_GL backend (egl / osmesa) as long as PyOpenGL is not bound elsewhere.
    """
    from mujoco.rendering.classic import gl_context as glc

    want = os.environ.get("MUJOCO_GL", "").lower()
    current = getattr(getattr(glc, "GLContext", None), "__module__", "") or ""
    if want in ("egl", "osmesa") and not current.startswith(f"mujoco.{want}"):
        platform = os.environ.get("PYOPENGL_PLATFORM")
        if platform in (None, "", want):
            try:
                mod = importlib.import_module(f"mujoco.{want}")
                glc.GLContext = mod.GLContext
                current = mod.GLContext.__module__
            except Exception as e:  # keep MuJoCo's choice; the error below will say which one failed
                warnings.warn(f"roloma_sim.render: cannot switch MuJoCo to MUJOCO_GL={want}: {e}", RuntimeWarning)
    return current


class SceneRenderer:
    """An open offscreen renderer for one compiled Scene; use as a context manager (closes the GL context).

    width, height [px]; shadows / reflections: override the config (`render.shadows`, `render.reflections`);
    show_collision / show_sites: also draw geom group 3 / site group 4.
    """

    def __init__(self, scene: Scene, width: int | None = None, height: int | None = None, *,
                 shadows: bool | None = None, reflections: bool | None = None,
                 show_collision: bool | None = None, show_sites: bool | None = None):
        if scene.model is None:
            scene.compile()
        self.scene = scene
        rc = scene.settings.render
        self.width = int(width or rc.width)
        self.height = int(height or rc.height)
        m = scene.model
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, self.height)
        self.data = mujoco.MjData(m)
        self._r = None
        backend = _gl_backend()
        try:
            self._r = mujoco.Renderer(m, self.height, self.width)
        except Exception as e:
            raise RuntimeError(
                f"could not create an offscreen MuJoCo renderer (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}, "
                f"GL context {backend or 'none'}: {e}); install Mesa EGL (libegl1 libegl-mesa0 "
                "libgl1-mesa-dri) or OSMesa (libosmesa6) and "
                "set MUJOCO_GL before the first `import mujoco`") from e
        self.option = mujoco.MjvOption()
        show_collision = rc.show_collision if show_collision is None else show_collision
        show_sites = rc.show_sites if show_sites is None else show_sites
        self.option.geomgroup[3] = 1 if show_collision else 0
        self.option.sitegroup[4] = 1 if show_sites else 0
        self.shadows = bool(rc.shadows if shadows is None else shadows)
        self.reflections = bool(rc.reflections if reflections is None else reflections)
        self.camera_defaults = dataclasses.asdict(rc.camera)

    # ---- camera ------------------------------------------------------------------------------------------
    def make_camera(self, camera: dict | None = None) -> mujoco.MjvCamera:
        """A free MjvCamera from a dict (missing keys from the config) aimed at the robot base."""
        c = {**self.camera_defaults, **(camera or {})}
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        if "lookat" in c:
            look = np.asarray(c["lookat"], dtype=float)
        else:
            base = self.data.qpos[self.scene.robot_map.qpos_adr:self.scene.robot_map.qpos_adr + 3]
            offset = np.asarray(c["lookat_offset"], dtype=float)
            look = np.asarray(base, dtype=float) + offset
        cam.lookat[:] = look
        cam.distance = float(c["distance"])
        cam.azimuth = float(c["azimuth"])
        cam.elevation = float(c["elevation"])
        return cam

    # ---- rendering -----------------------------------------------------------------------------------------
    def render_q(self, q: np.ndarray, camera: dict | str | None = None) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of the robot at configuration q (Pinocchio convention)."""
        self.scene.set_state(self.data, q, None, model=self.scene.model, forward=False)
        mujoco.mj_kinematics(self.scene.model, self.data)
        mujoco.mj_camlight(self.scene.model, self.data)
        return self.render_data(self.data, camera)

    def render_data(self, data: mujoco.MjData, camera: dict | str | None = None) -> np.ndarray:
        """RGB image of an MjData whose kinematics are up to date (e.g. during a simulation)."""
        if isinstance(camera, str):
            cam = camera
        else:
            if data is not self.data:
                self.data.qpos[:] = data.qpos
            cam = self.make_camera(camera)
        self._r.update_scene(data, camera=cam, scene_option=self.option)
        flags = self._r.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.reflections
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = True
        return self._r.render().copy()

    def close(self) -> None:
        if getattr(self, "_r", None) is not None:
            self._r.close()
            self._r = None

    def __enter__(self) -> "SceneRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover - safety net; close() is the API
        try:
            self.close()
        except Exception:
            pass


def _save_png(img: np.ndarray, path: Path) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, img)
    return path


def render_image(q: np.ndarray | None = None, scene: Scene | None = None, width: int = 640, height: int = 480,
                 camera: dict | str | None = None, **renderer_kw) -> np.ndarray:
    """RGB image (uint8) of configuration q (default standing) in `scene` (default: robot + floor)."""
    scene = scene if scene is not None else Scene()
    if scene.model is None:
        scene.compile()
    q = scene.robot.q_standing if q is None else q
    with SceneRenderer(scene, width, height, **renderer_kw) as r:
        return r.render_q(q, camera)


def render_png(q: np.ndarray | None, path: str | Path, scene: Scene | None = None, width: int = 640,
               height: int = 480, camera: dict | str | None = None, **renderer_kw) -> Path:
    """Render configuration q (Pinocchio convention; None = standing) to a PNG file; returns the path.

    camera: dict overriding config/sim.yaml `render.camera` (distance, azimuth, elevation, lookat[_offset])
    or a named model camera. renderer_kw: shadows, reflections, show_collision, show_sites.
    """
    return _save_png(render_image(q, scene, width, height, camera, **renderer_kw), Path(path))


def render_frames(qs: Iterable[np.ndarray], scene: Scene | None = None, width: int = 640, height: int = 480,
                  camera: dict | str | None = None, follow: bool = True, **renderer_kw) -> list[np.ndarray]:
    """Images of a sequence of configurations; the camera follows the base unless `follow=False`
    (then it stays aimed where it looked at the first frame)."""
    scene = scene if scene is not None else Scene()
    frames = []
    with SceneRenderer(scene, width, height, **renderer_kw) as r:
        fixed = None
        for q in qs:
            if not follow and not isinstance(camera, str):
                if fixed is None:
                    r.scene.set_state(r.data, q, model=r.scene.model, forward=False)
                    fixed = {**(camera or {}), "lookat": r.make_camera(camera).lookat.copy()}
                frames.append(r.render_q(q, fixed))
            else:
                frames.append(r.render_q(q, camera))
    return frames


def write_mp4(frames: Iterable[np.ndarray], path: str | Path, fps: float | None = None) -> int:
    """Write RGB frames (uint8, equal sizes; a list or a generator: each is encoded as it comes, so a long video
    needs no memory for its frames) to an H.264 MP4 with imageio-ffmpeg; returns the number of frames written.
    ValueError (and no file) if there were none."""
    import imageio.v2 as iio2

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = float(fps) if fps is not None else 30.0
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise ValueError("write_mp4: no frames")
    n = 0
    with iio2.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                         ffmpeg_log_level="error") as w:
        for f in itertools.chain([first], frames):
            w.append_data(np.asarray(f, dtype=np.uint8))
            n += 1
    return n


if __name__ == "__main__":  # python -m roloma_sim.render [out.png]
    import sys

    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/standing.png")
    t0 = time.perf_counter()
    sc = Scene()
    sc.compile()
    t1 = time.perf_counter()
    render_png(None, out, sc)
    print(f"{out}: scene {t1 - t0:.2f} s, render {time.perf_counter() - t1:.2f} s")
