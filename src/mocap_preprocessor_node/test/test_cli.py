"""The ``preprocess`` command-line tool."""
import numpy as np
import pytest

from mocap_preprocessor_node.cli import main, read_gait_csv
from mocap_preprocessor_node.testing import synthetic_robot_gait, walking_bvh_rotations, write_bvh


@pytest.fixture
def robot_csv(tmp_path):
    names, t, q = synthetic_robot_gait(n_cycles=5, period=1.6, rate=50.0)
    p = tmp_path / "robot.csv"
    np.savetxt(p, np.column_stack([t, q]), delimiter=",", header="time_s," + ",".join(names),
               comments="")
    return p, names, t, q


def test_cli_writes_csv_and_plots(tmp_path, robot_csv, capsys):
    rc_path, names, t, q = robot_csv
    rots, _ = walking_bvh_rotations(500)
    bvh = tmp_path / "walk.bvh"
    bvh.write_text(write_bvh(rots, 500, rate=100.0))
    out = tmp_path / "out" / "ref.csv"
    plots = tmp_path / "plots"
    assert main([str(bvh), "-o", str(out), "--robot-gait", str(rc_path), "--cycles", "3",
                 "--plots", str(plots)]) == 0
    header = out.read_text().splitlines()[0]
    assert header == "time_s," + ",".join(names)
    rn, rt, rq = read_gait_csv(out)
    assert rn == names and rq.shape == q.shape
    np.testing.assert_allclose(rt, t, atol=1e-9)
    for f in ("1_retargeted", "2_segments_dtw", "3_symmetry", "4_fourier", "5_final_vs_robot"):
        png = plots / f"{f}.png"
        assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert "K = 3" in capsys.readouterr().out


def test_cli_default_reference_npz(tmp_path, robot_csv):
    rc_path, names, t, q = robot_csv
    out = tmp_path / "ref.npz"
    assert main(["-o", str(out), "--robot-gait", str(rc_path)]) == 0
    z = np.load(out)
    assert tuple(z["joint_names"]) == names and z["positions"].shape == q.shape


def test_cli_bad_input_exit_code_and_message(tmp_path, robot_csv, capsys):
    rc_path, *_ = robot_csv
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n")
    assert main([str(bad), "-o", str(tmp_path / "x.csv"), "--robot-gait", str(rc_path)]) == 2
    err = capsys.readouterr().err
    assert "bad.bvh" in err and "step 'import'" in err
    assert not (tmp_path / "x.csv").exists()
    assert main([str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "x.csv"),
                 "--robot-gait", str(rc_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_strict_cycles(tmp_path, robot_csv, capsys):
    rc_path, *_ = robot_csv
    rots, _ = walking_bvh_rotations(500)
    bvh = tmp_path / "walk.bvh"
    bvh.write_text(write_bvh(rots, 500, rate=100.0))
    assert main([str(bvh), "-o", str(tmp_path / "x.csv"), "--robot-gait", str(rc_path),
                 "--strict-cycles"]) == 2
    assert "only 3 complete gait cycle(s), 5 asked" in capsys.readouterr().err
