"""The CPG gait and the HOAP-2 motion-file loader."""
import math

import numpy as np
import pytest

from gait_sim_node.gait import (CPGParams, cpg_feet, cpg_gait, cpg_positions, cpg_standing,
                                estimate_cycle_period, leg_ik, load_motion_file, read_motion_file)
from gait_sim_node.model import WALKING_JOINTS, load_model
from gait_sim_node.trial import validate_gait


def _fk(hp, hr, kn, ap, ar, l1=0.1, l2=0.1):
    """Forward kinematics of the leg chain (pitch->roll->knee->ankle pitch->ankle roll)."""
    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rx(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    R_thigh = ry(hp) @ rx(hr)
    knee = R_thigh @ np.array([0, 0, -l1])
    R_shank = R_thigh @ ry(kn)
    ankle = knee + R_shank @ np.array([0, 0, -l2])
    R_foot = R_shank @ ry(ap) @ rx(ar)
    return ankle, R_foot


@pytest.mark.parametrize("p", [(0.0, 0.0, -0.17), (0.02, -0.015, -0.16), (-0.03, 0.02, -0.18)])
def test_leg_ik_reaches_target_with_flat_sole(p):
    q = [float(v[0]) for v in leg_ik(*[np.array([c]) for c in p])]
    ankle, R = _fk(*q)
    assert np.allclose(ankle, p, atol=1e-9)
    assert np.allclose(R[:, 2], [0, 0, 1], atol=1e-9)      # sole normal vertical
    assert q[2] > 0                                          # knee flexes forward (+)


def test_cpg_gait_shape_and_limits():
    g = cpg_gait(CPGParams(), n_cycles=5, control_rate=100.0)
    spc = int(round(CPGParams().cycle_period * 100))
    assert g.joint_names == WALKING_JOINTS
    assert g.positions.shape == (5 * spc, 21) and g.times.shape == (5 * spc,)
    assert g.times[0] == 0 and np.allclose(np.diff(g.times), 0.01)
    assert g.n_cycles == 5 and g.samples_per_cycle == spc
    validate_gait(load_model(), g, 100.0)
    # periodic: cycle k equals cycle 0
    assert np.allclose(g.positions[:spc], g.positions[2 * spc:3 * spc])
    # left/right antiphase: the left knee lags the right by half a cycle
    lk, rk = g.column("lleg_joint_4"), g.column("rleg_joint_4")
    assert np.allclose(lk[: spc // 2], rk[spc // 2: spc], atol=1e-9)


def test_cpg_has_strong_sway_and_bent_knees_compared_to_human_norms():
    """Kinematic check of what the method starts from (measured in simulation in test_trial):
    knees never straighten (human gait: ~5 deg at heel strike, mean over the cycle ~20-25 deg,
    Winter 2009), and the commanded pelvis sway is several times a human's lateral CoM
    excursion scaled to the HOAP-2 leg (~±2.5 cm for a 0.9 m leg -> ~±0.6 cm for 0.2 m)."""
    p = CPGParams()
    g = cpg_gait(p, 1)
    knees = np.degrees(np.r_[g.column("lleg_joint_4"), g.column("rleg_joint_4")])
    assert knees.min() > 45.0 and knees.mean() > 55.0
    human_scaled_sway = 0.025 * (0.2 / 0.9)
    feet = cpg_feet(p, 2 * np.pi * g.times / g.cycle_period)
    sway = -(feet["l"][1])                      # pelvis y relative to the left foot line
    assert 0.5 * np.ptp(sway) > 3 * human_scaled_sway


def test_cpg_standing_is_start_of_ramp():
    p = CPGParams()
    phi = np.linspace(0, 2 * np.pi, 50)
    assert np.allclose(cpg_positions(p, phi, 0.0), cpg_standing(p))


def test_gait_repeat_and_with_joints():
    g = cpg_gait(CPGParams(), 1)
    g3 = g.repeat(3)
    assert g3.n_cycles == 3 and len(g3.times) == 3 * len(g.times)
    assert np.allclose(g3.positions[len(g.times):2 * len(g.times)], g.positions)
    sub = g.with_joints(["lleg_joint_4", "head_joint_1"], fill={"head_joint_1": 0.1})
    assert np.allclose(sub.positions[:, 0], g.column("lleg_joint_4"))
    assert np.all(sub.positions[:, 1] == 0.1)


def test_estimate_cycle_period():
    t = np.arange(0, 12, 0.01)
    x = np.sin(2 * np.pi * t / 2.37) + 0.3 * np.sin(4 * np.pi * t / 2.37)
    assert estimate_cycle_period(t, x) == pytest.approx(2.37, abs=0.02)


# ------------------------------------------------------------------ motion files
def test_motion_file_first_line(shared_dir):
    t, q = read_motion_file(shared_dir / "hoap2" / "webots_walk_part.csv")
    assert len(t) == 13199 and t[1] == pytest.approx(0.001)
    first = dict(zip(WALKING_JOINTS, np.degrees(q[0])))
    for side in "lr":
        assert first[f"{side}leg_joint_3"] == pytest.approx(-20, abs=0.5)     # hip pitch
        assert first[f"{side}leg_joint_4"] == pytest.approx(40, abs=0.5)      # knee
        assert first[f"{side}leg_joint_5"] == pytest.approx(-22, abs=0.5)     # ankle pitch
        assert first[f"{side}arm_joint_1"] == pytest.approx(90, abs=0.5)      # arms down
        assert first[f"{side}arm_joint_4"] == pytest.approx(-25, abs=0.5)     # elbows
    assert first["larm_joint_2"] == pytest.approx(10, abs=0.5)
    assert first["rarm_joint_2"] == pytest.approx(-10, abs=0.5)


def test_motion_file_matches_reference_conversion(shared_dir):
    """The independent radians conversion shipped with the data agrees sample by sample."""
    t, q = read_motion_file(shared_dir / "hoap2" / "webots_walk_part.csv")
    ref = np.genfromtxt(shared_dir / "hoap2" / "webots_walk_part_radians.csv", delimiter=",", names=True)
    for j, n in enumerate(WALKING_JOINTS):
        assert np.allclose(q[::97, j], ref[n][::97], atol=2e-5), n


def test_load_motion_file_resamples_to_whole_cycles(shared_dir):
    path = shared_dir / "hoap2" / "webots_walk_part.csv"
    g = load_motion_file(path, control_rate=100.0)
    assert g.cycle_period == pytest.approx(2.5, abs=0.1)     # hip-roll peaks 2.43..2.53 s apart
    assert g.n_cycles == 5
    assert len(g.times) == g.n_cycles * g.samples_per_cycle
    assert np.allclose(np.diff(g.times), 0.01)
    validate_gait(load_model(), g, 100.0)
    t, q = read_motion_file(path)
    k = WALKING_JOINTS.index("lleg_joint_4")
    assert np.allclose(g.positions[::50, k], np.interp(g.times[::50], t, q[:, k]))
    # knee between 40 and 70 deg, as measured on the source
    knee = np.degrees(g.column("lleg_joint_4"))
    assert knee.min() == pytest.approx(40, abs=1.5) and knee.max() == pytest.approx(70, abs=1.5)
    # slower playback stretches time
    slow = load_motion_file(path, control_rate=100.0, playback_speed=0.5, n_cycles=2)
    assert slow.cycle_period == pytest.approx(2 * g.cycle_period, abs=0.05)
    assert np.allclose(slow.standing_pose(), g.standing_pose())
    with pytest.raises(ValueError, match="cycles"):
        load_motion_file(path, n_cycles=9)


def test_read_motion_file_rejects_malformed(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("1,2,3,4\n")
    with pytest.raises(ValueError, match="23 fields"):
        read_motion_file(f)
    f.write_text("1,2," + ",".join(["x"] * 21) + "\n")
    with pytest.raises(ValueError, match="bad.csv:1"):
        read_motion_file(f)
