"""Retargeting: HOAP-2 signs and neutral pose, on synthetic skeletons with known angles."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_preprocessor_node.bvh import load_bvh
from mocap_preprocessor_node.errors import MocapError
from mocap_preprocessor_node.retarget import (DEFAULT_ROBOT_JOINTS, arm_angles, mirror_partner,
                                              mirror_sign, resolve_segments, retarget)
from mocap_preprocessor_node.testing import walking_bvh_rotations, write_bvh


def _motion(tmp_path, rots, n, order="ZXY", name="s.bvh"):
    p = tmp_path / name
    p.write_text(write_bvh(rots, n, order=order))
    return load_bvh(p, drop_tpose=False)


def test_rest_pose_maps_to_robot_zero_pose(tmp_path):
    h = retarget(_motion(tmp_path, {}, 5))
    d = dict(zip(h.joint_names, np.degrees(h.angles[0])))
    for j in DEFAULT_ROBOT_JOINTS:
        if j.endswith(("arm_joint_1", "arm_joint_2", "arm_joint_3", "arm_joint_4")):
            continue
        assert abs(d[j]) < 1e-6, j
    # skeleton rest pose has the arms out sideways (T-pose): shoulder roll ±90°, pitch 0
    assert d["larm_joint_2"] == pytest.approx(90, abs=1e-6)
    assert d["rarm_joint_2"] == pytest.approx(-90, abs=1e-6)
    assert d["larm_joint_4"] == pytest.approx(0, abs=1e-6)


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "ZYX"])
def test_hip_and_knee_flexion_signs(tmp_path, order):
    """Hip flexion reads as negative hip pitch, knee flexion as positive knee (HOAP2_SPEC §2)."""
    n = 120
    rots, truth = walking_bvh_rotations(n)
    h = retarget(_motion(tmp_path, rots, n, order))
    for s in "lr":
        np.testing.assert_allclose(np.degrees(h.column(f"{s}leg_joint_3")),
                                   -truth[f"hip_flexion_{s}"], atol=1e-3)
        np.testing.assert_allclose(np.degrees(h.column(f"{s}leg_joint_4")),
                                   truth[f"knee_flexion_{s}"], atol=1e-3)
        assert np.abs(h.column(f"{s}leg_joint_2")).max() < 1e-6  # no roll was written
    # no ankle rotation was written: the foot keeps the shank's orientation
    assert np.abs(h.column("lleg_joint_5")).max() < 1e-6


def test_abduction_and_ankle_signs(tmp_path):
    n = 3
    a = np.radians([0.0, 10.0, 20.0])
    # left thigh abducted (foot moves +X = left), right thigh abducted (foot moves -X)
    rots = {"LeftUpLeg": Rotation.from_euler("z", a[:, None]), "RightUpLeg": Rotation.from_euler("z", -a[:, None]),
            # toes down = plantar flexion: foot rotates about +X (toe, along +Z, goes to -Y)
            "LeftFoot": Rotation.from_euler("x", a[:, None])}
    h = retarget(_motion(tmp_path, rots, n))
    np.testing.assert_allclose(h.column("lleg_joint_2"), a, atol=1e-9)    # + = abduction
    np.testing.assert_allclose(h.column("rleg_joint_2"), -a, atol=1e-9)   # − = abduction
    np.testing.assert_allclose(h.column("lleg_joint_5"), a, atol=1e-9)    # + = toes down


def test_trunk_lean_is_positive_waist(tmp_path):
    a = np.radians([0.0, 15.0])
    h = retarget(_motion(tmp_path, {"Spine": Rotation.from_euler("x", a[:, None])}, 2))  # chest leans forward
    np.testing.assert_allclose(h.column("body_joint_1"), a, atol=1e-9)


def test_arm_angles_conventions():
    u = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 0, 1.0], [0, 1.0, 0]])
    f = np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    pitch, roll, yaw, elbow = arm_angles(u, f)
    np.testing.assert_allclose(np.degrees(pitch[:3]), [0, 90, -90], atol=1e-9)  # fwd, hang, up
    assert np.degrees(roll[3]) == pytest.approx(90)                             # out left
    assert np.degrees(elbow[1]) == pytest.approx(-90)   # hanging arm, forearm forward: flexion −
    assert np.degrees(elbow[0]) == pytest.approx(0)


def test_hanging_arm_swinging_forward(tmp_path):
    """Arms down with a forward swing: pitch below 90° when the arm moves forward."""
    n = 2
    down = Rotation.from_euler("z", [[-90], [-90]], degrees=True)     # left arm from +X down to -Y
    fwd = Rotation.from_euler("x", [[0], [-30]], degrees=True)        # ...then swung toward +Z
    rots = {"LeftArm": fwd * down}
    h = retarget(_motion(tmp_path, rots, n))
    np.testing.assert_allclose(np.degrees(h.column("larm_joint_1")), [90, 60], atol=1e-6)
    np.testing.assert_allclose(np.degrees(h.column("larm_joint_2")), [0, 0], atol=1e-6)


def test_mirror_table():
    assert mirror_partner("lleg_joint_2") == "rleg_joint_2"
    assert mirror_partner("rarm_joint_4") == "larm_joint_4"
    assert mirror_partner("body_joint_1") is None
    assert mirror_sign("lleg_joint_3") == 1 and mirror_sign("lleg_joint_2") == -1
    assert mirror_sign("lleg_joint_1") == -1 and mirror_sign("larm_joint_2") == -1


def test_missing_segments_error():
    with pytest.raises(MocapError, match="no segment found") as e:
        resolve_segments(["Hips", "Spine", "Head"], source="f.bvh")
    assert e.value.step == "retarget"


def test_unknown_robot_joint(tmp_path):
    with pytest.raises(MocapError, match="no retargeting rule"):
        retarget(_motion(tmp_path, {}, 2), joint_names=("head_joint_1",))


@pytest.mark.shared_data
def test_cmu_retarget_ranges(shared_dir):
    h = retarget(load_bvh(shared_dir / "mocap/cmu/35_04.bvh"))
    d = {j: np.degrees(h.column(j)) for j in h.joint_names}
    for s in "lr":
        assert 60 < d[f"{s}leg_joint_4"].max() < 85 and d[f"{s}leg_joint_4"].min() > 0
        assert d[f"{s}leg_joint_3"].min() < -20      # hip flexion (negative) in swing
        assert d[f"{s}leg_joint_3"].max() > 5        # hip extension in late stance
        assert 80 < np.mean(d[f"{s}arm_joint_1"]) < 120   # arms hang (90° = hanging)
        assert np.all(d[f"{s}arm_joint_4"] < 0)      # elbows flexed (− = flexion)
        assert np.abs(d[f"{s}leg_joint_6"]).max() < 15   # feet roughly flat


def test_any_world_axes_and_naming(tmp_path):
    """A Z-up file with Mixamo-style prefixed names retargets exactly like the Y-up original."""
    n = 150
    rots, _ = walking_bvh_rotations(n)
    rots["LeftFoot"] = Rotation.from_euler("x", np.radians(10 * np.sin(np.arange(n) / 9))[:, None])
    rots["LeftArm"] = Rotation.from_euler("z", [[-80]] * n, degrees=True)
    base = retarget(_motion(tmp_path, rots, n))
    p = tmp_path / "zup.bvh"
    p.write_text(write_bvh(rots, n, order="XYZ", world=Rotation.from_euler("x", 90, degrees=True),
                           prefix="mixamorig:"))
    other = retarget(load_bvh(p, drop_tpose=False))
    np.testing.assert_allclose(other.angles, base.angles, atol=1e-6)
    assert np.ptp(base.column("lleg_joint_5")) > 0.3   # the test moves the ankle
