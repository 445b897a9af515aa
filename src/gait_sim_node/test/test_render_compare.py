"""`render --compare`: gait CSVs (``time_s,<joints>``) load as gaits, and the initial and an optimised
gait are rendered side by side (2x2 grid GIF, PNG stills, side-view filmstrip)."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import warnings

import numpy as np
import pytest
from PIL import Image

from gait_sim_node import gait, render
from gait_sim_node.gait import cpg_gait, cpg_standing
from gait_sim_node.model import WALKING_JOINTS


needs_gl = pytest.mark.skipif(bool(render.offscreen_gl_missing()), reason=render.offscreen_gl_missing() or "n/a")


def write_csv(path: pathlib.Path, names, times, positions) -> pathlib.Path:
    """A gait CSV as the optimiser and the preprocess CLI write it."""
    gait.write_trajectory_csv(path, names, times, positions)
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "osmesa")
    return subprocess.run([sys.executable, "-m", "gait_sim_node.render", *args],
                          capture_output=True, text=True, timeout=300, env=env)


# ---------------------------------------------------------------------------------------- loading

def test_csv_of_cpg_gait_loads_as_the_same_gait(tmp_path):
    g = cpg_gait()
    path = write_csv(tmp_path / "cpg.csv", g.joint_names, g.times, g.positions)
    assert gait.is_trajectory_csv(path)
    h = render.load_gait(str(path))
    assert h.joint_names == tuple(WALKING_JOINTS)
    np.testing.assert_allclose(h.positions, g.positions, rtol=0, atol=1e-8)
    np.testing.assert_allclose(h.times, g.times, rtol=0, atol=1e-12)
    assert h.n_cycles == 5 and h.cycle_period == pytest.approx(g.cycle_period)
    assert h.samples_per_cycle == g.samples_per_cycle
    np.testing.assert_allclose(h.standing, cpg_standing(), atol=1e-12)
    # n_cycles sets the cycle period: T dt / n_cycles
    one = render.load_gait(str(path), n_cycles=1)
    assert one.n_cycles == 1 and one.cycle_period == pytest.approx(len(g.times) / 100.0)


def test_csv_subset_of_joints_and_time_offset(tmp_path):
    g = cpg_gait()
    legs = [n for n in g.joint_names if "leg" in n]
    cols = [g.index(n) for n in legs]
    path = write_csv(tmp_path / "legs.csv", legs, g.times + 2.5, g.positions[:, cols])
    h = render.load_gait(str(path))
    assert h.joint_names == tuple(WALKING_JOINTS) and h.times[0] == 0.0
    stand = cpg_standing()
    for k, n in enumerate(WALKING_JOINTS):
        expected = g.column(n) if n in legs else np.full(len(g.times), stand[k])
        np.testing.assert_allclose(h.column(n), expected, atol=1e-8, err_msg=n)


def test_motion_file_is_not_taken_for_a_gait_csv(tmp_path):
    p = tmp_path / "walk.csv"
    p.write_text("1,0," + ",".join(["0"] * 21) + "\n")
    assert not gait.is_trajectory_csv(p)


def _good_rows(n: int = 20) -> list[str]:
    return [f"{k / 100:.2f},0.1,0.2" for k in range(n)]


@pytest.mark.parametrize("lines, n_cycles, problem", [
    (["time_s,lleg_joint_4,knee"] + _good_rows(), 1, "unknown joint name.*knee"),
    (["time_s,lleg_joint_4,lleg_joint_4"] + _good_rows(), 1, "duplicate joint name.*lleg_joint_4"),
    (["time_s,lleg_joint_4,rleg_joint_4"] + _good_rows(5) + ["0.05,nan,0.2"] + _good_rows(20)[6:], 1,
     r":7: NaN/inf in lleg_joint_4"),
    (["time_s,lleg_joint_4,rleg_joint_4"] + _good_rows(5) + ["0.05,0.1"] + _good_rows(20)[6:], 1,
     r":7: ragged row: 2 fields, the header has 3"),
    (["time_s,lleg_joint_4,rleg_joint_4", "0,0.1,0.2"], 1, "1 data row.*at least 2"),
    (["time_s,lleg_joint_4,rleg_joint_4"], 1, "0 data row"),
    (["time_s,lleg_joint_4,rleg_joint_4"] + _good_rows(5) + ["0.05,abc,0.2"] + _good_rows(20)[6:], 1,
     "lleg_joint_4 is not a number: 'abc'"),
    (["time_s"] + [f"{k / 100:.2f}" for k in range(20)], 1, "no joint columns"),
    (["time_s,lleg_joint_4,rleg_joint_4"] + [f"{k / 50:.2f},0.1,0.2" for k in range(20)], 1,
     "must step by 1/100 s"),
    (["time_s,lleg_joint_4,rleg_joint_4"] + _good_rows(21), 5, "21 rows are not 5 whole gait cycles"),
])
def test_bad_csv_raises_value_error_naming_the_problem(tmp_path, lines, n_cycles, problem):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=problem):
        render.load_gait(str(path), n_cycles=n_cycles)


def test_missing_gait_file_names_the_option(tmp_path):
    with pytest.raises(ValueError, match="--compare .*does not exist"):
        render.load_gait(str(tmp_path / "nope.csv"), what="--compare")


# -------------------------------------------------------------------------------------- rendering

@needs_gl
def test_render_comparison_writes_2x2_grid_and_stills(tmp_path):
    g = cpg_gait()
    csv_path = write_csv(tmp_path / "cpg.csv", g.joint_names, g.times, g.positions)
    out = tmp_path / "compare"
    W, H = 160, 120
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = render.render_comparison("cpg", str(csv_path), out_dir=out, cycles=1, width=W, height=H,
                                       fps=5, snapshots=2, mp4=True)
    assert not res.fell and len(res.outcomes) == 2 and res.labels == ("initial", "optimised")
    names = {p.name for p in res.paths()}
    assert {"compare.gif", "compare_snapshot_0.png", "compare_snapshot_1.png",
            "compare_filmstrip_side.png"} <= names
    assert all(pathlib.Path(p).is_file() for p in res.paths())
    try:
        import imageio_ffmpeg  # noqa: F401
        assert res.mp4 is not None and res.mp4.is_file()
    except ImportError:        # skipped with a warning, not an error
        assert res.mp4 is None
        assert any(issubclass(w.category, render.RenderWarning) and "mp4" in str(w.message) for w in caught)

    gif = Image.open(out / "compare.gif")
    assert gif.size == (2 * W, 2 * H)          # rows initial / optimised, columns front / side
    assert gif.n_frames == res.frames > 10
    for k in range(2):
        snap = np.asarray(Image.open(out / f"compare_snapshot_{k}.png").convert("RGB")).astype(float)
        assert snap.shape == (2 * H, 2 * W, 3)
        # the CSV holds the CPG gait itself and the runs are noise free: both rows show the same
        # walk (below the label band; the CSV's 9 digits may move a pixel's shade)
        top, bottom = snap[20:H], snap[H + 20:]
        assert np.abs(top - bottom).mean() < 2.0
        # the robot is in each view: the centre differs from the background corner
        for r in range(2):
            for c in range(2):
                view = snap[r * H:(r + 1) * H, c * W:(c + 1) * W]
                centre = view[30:110, 50:110].reshape(-1, 3)
                corner = view[100:, :20].reshape(-1, 3).mean(axis=0)
                assert np.abs(centre - corner).sum(axis=1).max() > 60
    strip = Image.open(out / "compare_filmstrip_side.png")
    assert strip.size == (2 * W, 2 * H)        # 2 stills per row, 2 rows


@needs_gl
def test_fallen_trial_holds_its_last_frame(tmp_path):
    g = cpg_gait()
    q = g.positions.copy()
    q[:, g.index("body_joint_1")] += 1.2       # trunk pitched far forward: the robot falls over
    csv_path = write_csv(tmp_path / "fall.csv", g.joint_names, g.times, q)
    W, H = 64, 48
    res = render.render_comparison("cpg", str(csv_path), out_dir=tmp_path / "out", cycles=1,
                                   width=W, height=H, fps=5, snapshots=2)
    assert res.fell and "optimised:" in res.fall_reason
    assert not res.outcomes[0].fell and res.outcomes[1].fell
    gif = Image.open(res.gif)
    frames = []
    for k in range(gif.n_frames):
        gif.seek(k)
        frames.append(np.asarray(gif.convert("RGB")).astype(float))
    # frames are 0.2 s apart; from a frame after the fall on, the optimised row (bottom) is frozen
    # (up to the GIF's per-frame palette) while the initial row (top) walks on
    k0 = int(res.outcomes[1].fall_time / 0.2) + 2
    assert len(frames) - k0 > 5
    moved = [np.abs(frames[k][:H] - frames[k - 1][:H]).mean() for k in range(k0, len(frames))]
    frozen = [np.abs(frames[k][H:] - frames[k - 1][H:]).mean() for k in range(k0, len(frames))]
    assert max(frozen) < 0.5 and max(moved) > 1.0, (moved, frozen)


# ------------------------------------------------------------------------------------ command line

def test_cli_missing_compare_file_exits_2(tmp_path):
    proc = run_cli("--compare", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--compare" in lines[0] and "missing.csv" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()     # nothing was rendered


def test_cli_bad_compare_csv_exits_2(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,lleg_joint_4,elbow\n0,0,0\n0.01,0,0\n")
    proc = run_cli("--compare", str(bad), "--stabilizer", "ankle", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown joint name" in lines[0] and "elbow" in lines[0], proc.stderr
