"""`render` writes PNG stills and an animated GIF of the initial gait (offscreen, OSMesa/EGL)."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image


from gait_sim_node.render import offscreen_gl_missing


@pytest.mark.skipif(bool(offscreen_gl_missing()), reason=offscreen_gl_missing() or "n/a")
def test_render_writes_snapshots_and_gif(tmp_path: pathlib.Path):
    out = tmp_path / "render"
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "osmesa")
    proc = subprocess.run(
        [sys.executable, "-m", "gait_sim_node.render", "--cycles", "1", "--out", str(out),
         "--width", "160", "--height", "120", "--fps", "5", "--snapshots", "3"],
        capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    printed = [pathlib.Path(line) for line in proc.stdout.split()]
    # every printed path exists, and the expected files are among them
    assert printed and all(p.is_file() for p in printed)
    names = {p.name for p in printed}
    assert {"walk.gif", "snapshot_0.png", "snapshot_1.png", "snapshot_2.png", "filmstrip_side.png"} <= names
    assert "Exception ignored" not in proc.stderr   # the renderer was closed explicitly

    snap = np.asarray(Image.open(out / "snapshot_1.png").convert("RGB"))
    assert snap.shape == (120, 320, 3)                  # front | side, 160 x 120 each
    # the robot is in the picture: the centre of each view differs from the background corners
    for view in (snap[:, :160], snap[:, 160:]):
        centre = view[30:110, 50:110].reshape(-1, 3).astype(float)
        corner = view[100:, :20].reshape(-1, 3).astype(float).mean(axis=0)
        assert np.abs(centre - corner).sum(axis=1).max() > 60
    strip = Image.open(out / "filmstrip_side.png")
    assert strip.size == (3 * 160, 120)

    gif = Image.open(out / "walk.gif")
    assert gif.n_frames > 10                              # 5 frames per simulated second
    gif.seek(0)
    first = np.asarray(gif.convert("RGB")).astype(float)
    gif.seek(gif.n_frames // 2)
    middle = np.asarray(gif.convert("RGB")).astype(float)
    assert np.abs(first - middle).mean() > 0.5          # it is an animation: the robot moves
