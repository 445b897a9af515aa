"""MVNX: files written in the documented MVNX structure from BVH data, read back."""
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from mocap_preprocessor_node.bvh import load_bvh
from mocap_preprocessor_node.errors import MocapError
from mocap_preprocessor_node.mvnx import NS, load_mvnx, motion_to_mvnx
from mocap_preprocessor_node.pipeline import preprocess_files
from mocap_preprocessor_node.preprocess import FewerCyclesWarning
from mocap_preprocessor_node.retarget import retarget
from mocap_preprocessor_node.testing import synthetic_robot_gait, walking_bvh_rotations, write_bvh


@pytest.fixture
def synthetic_bvh(tmp_path):
    rots, truth = walking_bvh_rotations(400, rate=100.0)
    p = tmp_path / "walk.bvh"
    p.write_text(write_bvh(rots, 400, rate=100.0))
    return p


def test_round_trip_synthetic(tmp_path, synthetic_bvh):
    m = load_bvh(synthetic_bvh, drop_tpose=False)
    out = tmp_path / "walk.mvnx"
    motion_to_mvnx(m, out, unit_m=0.01)
    root = ET.parse(out).getroot()
    assert root.tag == f"{{{NS}}}mvnx"
    subj = root.find(f"{{{NS}}}subject")
    assert subj.get("frameRate") == "100" and subj.get("segmentCount") == "23"
    assert len(subj.find(f"{{{NS}}}segments")) == 23 and len(subj.find(f"{{{NS}}}joints")) == 22
    types = [f.get("type") for f in subj.find(f"{{{NS}}}frames")]
    assert types[:2] == ["identity", "tpose"] and types.count("normal") == 400
    mv = load_mvnx(out)
    assert mv.n_frames == 400 and mv.frame_rate == 100.0 and len(mv.segment_names) == 23
    a, b = retarget(m).angles, retarget(mv).angles
    np.testing.assert_allclose(b, a, atol=1e-6)
    # the file's jointAngle (ISB ZXY, degrees) agrees with the retargeted knee (flexion = −Z)
    np.testing.assert_allclose(-mv.joint_angles["jLeftKnee"][:, 0],
                               np.degrees(retarget(mv).column("lleg_joint_4")), atol=1e-4)


@pytest.mark.shared_data
def test_round_trip_cmu_through_the_pipeline(tmp_path, shared_dir):
    bvh = shared_dir / "mocap/cmu/35_10.bvh"
    out = tmp_path / "35_10.mvnx"
    motion_to_mvnx(load_bvh(bvh), out, unit_m=0.0564)
    names, t, q = synthetic_robot_gait()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FewerCyclesWarning)
        r_bvh = preprocess_files([bvh], names, t, q, cycles=2)
        r_mvnx = preprocess_files([out], names, t, q, cycles=2)          # format from extension
        r_given = preprocess_files([out], names, t, q, cycles=2, fmt="mvnx")
    np.testing.assert_allclose(r_mvnx.positions, r_bvh.positions, atol=1e-6)
    np.testing.assert_array_equal(r_given.positions, r_mvnx.positions)


def _corrupt(tmp_path, synthetic_bvh, fn):
    m = load_bvh(synthetic_bvh, drop_tpose=False)
    p = tmp_path / "c.mvnx"
    motion_to_mvnx(m, p, unit_m=0.01)
    p.write_text(fn(p.read_text()))
    return p


def test_truncated_mvnx(tmp_path, synthetic_bvh):
    p = _corrupt(tmp_path, synthetic_bvh, lambda s: s[: len(s) // 2])
    with pytest.raises(MocapError, match="malformed XML at line") as e:
        load_mvnx(p)
    assert e.value.file == str(p)


def _frame_text(s, index, tag):
    start = s.index(f'index="{index}"')
    a = s.index(f"<{tag}>", start) + len(tag) + 2
    return a, s.index(f"</{tag}>", a)


def test_wrong_value_count_names_frame(tmp_path, synthetic_bvh):
    def drop_one(s):
        a, b = _frame_text(s, 5, "orientation")
        return s[:a] + s[a:b].rsplit(" ", 1)[0] + s[b:]
    with pytest.raises(MocapError, match="91 values, expected 92") as e:
        load_mvnx(_corrupt(tmp_path, synthetic_bvh, drop_one))
    assert e.value.frame == 5


def test_nan_position_names_frame(tmp_path, synthetic_bvh):
    def nan(s):
        a, b = _frame_text(s, 7, "position")
        return s[:a] + "nan " + s[a:b].split(" ", 1)[1] + s[b:]
    with pytest.raises(MocapError, match="NaN") as e:
        load_mvnx(_corrupt(tmp_path, synthetic_bvh, nan))
    assert e.value.frame == 7


def test_not_mvnx(tmp_path):
    p = tmp_path / "a.mvnx"
    p.write_text("<?xml version='1.0'?><bvh/>")
    with pytest.raises(MocapError, match="not <mvnx>"):
        load_mvnx(p)
