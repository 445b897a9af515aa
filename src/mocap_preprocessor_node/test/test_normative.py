"""The built-in normative reference and the pipeline entry points that use it."""
import numpy as np
import pytest

from mocap_preprocessor_node import preprocess as pp
from mocap_preprocessor_node.errors import MocapError
from mocap_preprocessor_node.normative import (KEYPOINTS, NORMATIVE_COEFFS, N_HARMONICS,
                                               evaluate_fourier, normative_angles)
from mocap_preprocessor_node.pipeline import default_reference, guess_format
from mocap_preprocessor_node.testing import synthetic_robot_gait


@pytest.mark.parametrize("curve,tol", [("hip_flexion", 3.0), ("knee_flexion", 4.0),
                                       ("ankle_dorsiflexion", 4.0)])
def test_fourier_series_reproduces_the_published_key_points(curve, tol):
    c = NORMATIVE_COEFFS[curve]
    assert len(c) == N_HARMONICS + 1
    pct = np.array([p for p, _ in KEYPOINTS[curve]]) / 100.0
    val = np.array([v for _, v in KEYPOINTS[curve]])
    np.testing.assert_allclose(evaluate_fourier(c, pct), val, atol=tol)


def test_normative_gait_events():
    ph = np.linspace(0, 1, 1001)[:-1]
    knee = evaluate_fourier(NORMATIVE_COEFFS["knee_flexion"], ph)
    # swing peak ~60° at ~70-75 %, loading-response wave at ~15 %
    assert 55 < knee.max() < 65 and 0.68 < ph[np.argmax(knee)] < 0.78
    early = knee[(ph > 0.05) & (ph < 0.3)]
    assert 14 < early.max() < 22
    ankle = evaluate_fourier(NORMATIVE_COEFFS["ankle_dorsiflexion"], ph)
    assert 0.55 < ph[np.argmin(ankle)] < 0.68 and ankle.min() < -14


def test_normative_angles_in_robot_conventions():
    h = normative_angles(n_cycles=5, rate=100.0)
    d = {j: np.degrees(h.column(j)) for j in h.joint_names}
    assert d["lleg_joint_3"].min() < -25 and d["lleg_joint_3"].max() > 5      # − = flexion
    assert d["lleg_joint_4"].min() > 0                                        # + = flexion
    assert d["lleg_joint_5"].max() > 14                                       # + = toes down
    assert 75 < d["larm_joint_1"].min() and d["larm_joint_1"].max() < 110     # ~90 = hanging
    assert np.all(d["larm_joint_4"] < 0) and np.all(d["rarm_joint_2"] < 0)
    # right = left half a cycle (0.55 s) later, mirrored for roll
    n = int(round(0.55 * 100))
    np.testing.assert_allclose(d["rleg_joint_4"][n:], d["lleg_joint_4"][:-n], atol=1e-6)
    np.testing.assert_allclose(d["rleg_joint_2"][n:], -d["lleg_joint_2"][:-n], atol=1e-6)


def test_default_reference_runs_the_pipeline_on_the_robot_axis():
    names, t, q = synthetic_robot_gait(n_cycles=5, period=1.6, rate=100.0)
    r = default_reference(names, t, q, keep_trace=True)
    assert r.n_cycles == 5 and r.warnings == []
    assert r.joint_names == names and r.positions.shape == q.shape
    kc = names.index("lleg_joint_4")
    np.testing.assert_allclose(t[pp.find_knee_peaks(r.positions[:, kc], 100.0)],
                               t[pp.find_knee_peaks(q[:, kc], 100.0)], atol=0.011)
    assert 55 < np.degrees(r.positions[:, kc].max()) < 65
    assert len(r.trace["segments"]) == 1


def test_guess_format():
    assert guess_format("a/b.BVH") == "bvh" and guess_format("x.mvnx") == "mvnx"
    assert guess_format("x.txt", "bvh") == "bvh"
    with pytest.raises(MocapError, match="cannot guess"):
        guess_format("x.c3d")
    with pytest.raises(MocapError, match="unknown format"):
        guess_format("x.bvh", "fbx")


def test_bad_robot_gait():
    names, t, q = synthetic_robot_gait()
    q2 = q.copy()
    q2[10, 3] = np.nan
    with pytest.raises(MocapError, match="non-finite") as e:
        default_reference(names, t, q2)
    assert e.value.step == "robot_gait" and e.value.frame == 10
    with pytest.raises(MocapError, match="knee"):
        default_reference(names, t, q, knee_joint="x")
    flat = np.zeros_like(q)
    with pytest.raises(MocapError, match="no walking") as e:
        default_reference(names, t, flat)
    assert e.value.step == "length"
