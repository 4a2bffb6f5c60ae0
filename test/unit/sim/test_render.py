"""Headless rendering of the roloma scene (MuJoCo offscreen, EGL/OSMesa)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from roloma_sim.render import SceneRenderer, render_frames, render_png, write_mp4  # sets MUJOCO_GL first
from roloma_sim.scene import Scene


@pytest.fixture(scope="module")
def scene():
    sc = Scene()
    sc.compile()
    return sc


def test_render_standing_png(scene, tmp_path):
    import imageio.v3 as iio

    path = tmp_path / "standing.png"
    t0 = time.perf_counter()
    out = render_png(scene.robot.q_standing, path, scene=scene, width=320, height=240)
    print(f"render_png 320x240 incl. GL context: {time.perf_counter() - t0:.2f} s")
    assert out == path and path.is_file() and path.stat().st_size > 0
    img = iio.imread(path)
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    assert img.std() > 10.0
    # the same view with the robot moved 100 m away is the "empty" scene
    q_far = scene.robot.q_standing.copy()
    q_far[0] += 100.0
    with SceneRenderer(scene, 320, 240) as r:
        cam = {"lookat": scene.robot.q_standing[:3] + np.array(scene.config["render"]["camera"]["lookat_offset"])}
        empty = r.render_q(q_far, cam)
        again = r.render_q(scene.robot.q_standing, cam)
    assert np.array_equal(again, img)           # deterministic, same camera
    differs = np.any(np.abs(img.astype(int) - empty.astype(int)) > 12, axis=-1)
    assert 0.05 < differs.mean() < 0.6, differs.mean()   # the robot covers a substantial, not total, area
    ys, xs = np.nonzero(differs)
    assert abs(xs.mean() - 160) < 80 and abs(ys.mean() - 120) < 70   # and is roughly centred
    corner = img[0, 0].astype(int)
    assert np.mean(np.any(np.abs(img.astype(int) - corner) > 12, axis=-1)) > 0.2


def test_render_frames_to_mp4(scene, tmp_path):
    q = scene.robot.q_standing
    qs = []
    for k in range(4):
        qk = q.copy()
        qk[0] += 0.05 * k
        qs.append(qk)
    frames = render_frames(qs, scene, width=160, height=120)
    assert len(frames) == 4 and frames[0].shape == (120, 160, 3)
    still = render_frames(qs, scene, width=160, height=120, follow=False)
    assert not np.array_equal(still[0], still[-1])
    assert write_mp4(frames, tmp_path / "clip.mp4", fps=10) == 4
    assert (tmp_path / "clip.mp4").stat().st_size > 0
    assert write_mp4((f for f in frames), tmp_path / "gen.mp4", fps=10) == 4        # a generator: streamed
    with pytest.raises(ValueError, match="no frames"):
        write_mp4([], tmp_path / "none.mp4")
