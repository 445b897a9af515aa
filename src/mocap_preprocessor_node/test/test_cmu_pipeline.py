"""The whole pipeline on the real CMU recordings (../shared/mocap/cmu): the issue's checks."""
import warnings

import numpy as np
import pytest
from scipy.signal import find_peaks

from mocap_preprocessor_node import preprocess as pp
from mocap_preprocessor_node.errors import MocapError
from mocap_preprocessor_node.pipeline import load_angles, preprocess_angles, preprocess_files
from mocap_preprocessor_node.retarget import mirror_sign
from mocap_preprocessor_node.testing import synthetic_robot_gait

pytestmark = pytest.mark.shared_data
FILES = ("35_04", "35_10", "35_28", "35_29")


@pytest.fixture(scope="module")
def cmu(shared_dir):
    return [shared_dir / "mocap/cmu" / f"{n}.bvh" for n in FILES]


@pytest.fixture(scope="module")
def recordings(cmu):
    return [load_angles(p) for p in cmu]


@pytest.fixture(scope="module")
def ref(recordings):
    names, t, q = synthetic_robot_gait()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pp.FewerCyclesWarning)
        return preprocess_angles(recordings, names, t, q, cycles=5, keep_trace=True)


def test_cycles_are_found_where_the_knee_flexes(recordings):
    """Cycle boundaries are the knee's swing peaks (the README's peak frames), and each cycle
    holds exactly two flexion waves: the swing peak and a smaller loading-response wave."""
    readme_left_peaks = {"35_04": [57, 192, 326], "35_10": [20, 154, 289],
                         "35_28": [44, 179, 317], "35_29": [148, 306, 469]}
    for name, rec in zip(FILES, recordings):
        knee = np.degrees(pp.despike(rec.angles)[:, rec.joint_names.index("lleg_joint_4")])
        peaks = pp.find_knee_peaks(np.radians(knee), rec.frame_rate)
        np.testing.assert_array_equal(peaks + rec.first_frame, readme_left_peaks[name])
        assert np.all(knee[peaks] > 55.0)
        for a, b in zip(peaks[:-1], peaks[1:]):
            cycle = knee[a:b + 1]
            inner, props = find_peaks(cycle, prominence=4.0)
            assert len(inner) == 1, (name, a, inner)       # the loading-response wave
            lr = cycle[inner[0]]
            assert 15.0 < lr < 45.0 and lr < knee[a] - 25.0
            assert 0.2 < inner[0] / (b - a) < 0.6           # early in the cycle after swing
            # extension minima on both sides of the loading wave
            assert cycle[:inner[0]].min() < lr - 4 and cycle[inner[0]:].min() < lr - 4


def test_fewer_cycles_than_asked(cmu, recordings):
    names, t, q = synthetic_robot_gait()
    with pytest.warns(pp.FewerCyclesWarning, match="only 2 complete gait cycle"):
        r = preprocess_angles(recordings[:1], names, t, q, cycles=5)
    assert r.n_cycles == 2 and any("only 2" in w for w in r.warnings)
    with pytest.raises(MocapError, match="only 2 complete gait cycle") as e:
        preprocess_files(cmu[:1], names, t, q, cycles=3, allow_fewer=False)
    assert e.value.step == "segment" and "35_04" in str(e.value)


def test_averaged_and_regularised_curves_are_smooth_and_periodic(ref):
    tr = ref.trace
    K = ref.n_cycles
    assert K == 2 and len(tr["segments"]) == 4
    names = list(tr["joint_names"])
    avg, reg = np.degrees(tr["averaged"]), np.degrees(tr["regular"])
    N = len(reg)
    for j in ("lleg_joint_4", "lleg_joint_3", "lleg_joint_5",
              "rleg_joint_4", "rleg_joint_3", "rleg_joint_5"):
        c = names.index(j)
        # the DTW average is already nearly periodic: its two cycles agree and most of its
        # spectrum is at the regular frequencies of Eq. 2
        half = N // K
        assert np.sqrt(np.mean((avg[:half, c] - avg[half:2 * half, c]) ** 2)) < 3.0, j
        assert pp.regularity_ratio(avg[:, c], K) > 4.0, j
        # Eq. 2 only removed that small irregular part
        assert np.sqrt(np.mean((reg[:, c] - avg[:, c]) ** 2)) < 2.0, j
        # periodic: exactly repeating cycles, and the wrap-around is a normal step
        np.testing.assert_allclose(reg[:half, c], reg[half:2 * half, c], atol=1e-6)
        steps = np.abs(np.diff(np.r_[reg[:, c], reg[0, c]]))
        assert steps[-1] <= 1.5 * np.percentile(steps, 99), j
        # smooth: velocities within the physiological range (< 600°/s, i.e. 5° per 1/120 s
        # sample; the swing knee reaches ~350-450°/s), accelerations below ~22000°/s²
        # (1.5° per sample²; swing reversal of the knee is ~10000-15000°/s²), and almost no
        # power above 8 Hz (gait kinematics lie below ~6 Hz)
        assert steps.max() < 5.0, j
        assert np.abs(np.diff(reg[:, c], 2)).max() < 1.5, j
        P = np.abs(np.fft.rfft(reg[:, c] - reg[:, c].mean())) ** 2
        f = np.fft.rfftfreq(N, 1.0 / tr["rate"])
        assert P[f > 8.0].sum() < 0.005 * P.sum(), j


def test_left_and_right_are_symmetric_after_the_symmetry_step(ref):
    tr = ref.trace
    names = list(tr["joint_names"])
    K, N = ref.n_cycles, len(tr["symmetric"])
    h = N / (2 * K)
    before_gap, after_gap = [], []
    for j in names:
        if not j.startswith(("lleg", "larm")):
            continue
        r = j.replace("l", "r", 1)
        m = mirror_sign(j)
        for seq, gaps in ((tr["averaged"], before_gap), (tr["symmetric"], after_gap)):
            pred = m * pp.shift_periodic(seq[:, names.index(j)], -h)
            gaps.append(np.abs(seq[:, names.index(r)] - pred).max())
    assert max(after_gap) < 1e-9
    assert max(before_gap) > np.radians(2.0)   # the recordings were not symmetric (README)
    # the regularised result stays symmetric
    reg = tr["regular"]
    kl, kr = names.index("lleg_joint_4"), names.index("rleg_joint_4")
    np.testing.assert_allclose(reg[:, kr], pp.shift_periodic(reg[:, kl], -h), atol=1e-9)


def test_output_has_exactly_the_robot_joints_and_length(recordings):
    names, t, q = synthetic_robot_gait(n_cycles=5, period=1.3, rate=50.0)
    order = np.random.default_rng(3).permutation(len(names))
    names = tuple(np.array(names)[order]) + ("head_joint_1",)
    q = np.column_stack([q[:, order], 0.05 * np.sin(t)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pp.FewerCyclesWarning)
        r = preprocess_angles(recordings, names, t, q, cycles=5)
    assert r.joint_names == names
    assert r.positions.shape == q.shape and np.array_equal(r.times, t)
    np.testing.assert_array_equal(r.positions[:, -1], q[:, -1])     # no human counterpart
    assert any("head_joint_1" in w for w in r.warnings)
    assert np.all(np.isfinite(r.positions))
    # the human knee peaks now sit at the robot's knee peaks
    kc = names.index("lleg_joint_4")
    rp = pp.find_knee_peaks(q[:, kc], 50.0)
    hp = pp.find_knee_peaks(r.positions[:, kc], 50.0)
    np.testing.assert_allclose(t[hp], t[rp], atol=0.021)


def test_measured_figures(ref, capsys):
    """The closing note's numbers: swing knee peak and hip flexion range (robot signs)."""
    names = list(ref.trace["joint_names"])
    reg = np.degrees(ref.trace["regular"])
    knee = reg[:, names.index("lleg_joint_4")]
    hip = -reg[:, names.index("lleg_joint_3")]          # flexion positive
    ankle = -reg[:, names.index("lleg_joint_5")]        # dorsiflexion positive
    with capsys.disabled():
        print(f"\nCMU (4 files, K={ref.n_cycles}): swing knee peak {knee.max():.1f} deg, "
              f"knee min {knee.min():.1f} deg; hip flexion {hip.min():.1f}..{hip.max():.1f} deg "
              f"(range {np.ptp(hip):.1f}); ankle dorsiflexion {ankle.min():.1f}..{ankle.max():.1f}")
    assert 55.0 < knee.max() < 80.0
    assert 30.0 < np.ptp(hip) < 55.0 and hip.max() > 15.0 and hip.min() < 0.0
