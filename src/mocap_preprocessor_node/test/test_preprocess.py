"""The preprocessing steps as pure functions, on synthetic signals with known answers."""
import warnings

import numpy as np
import pytest

from mocap_preprocessor_node import preprocess as pp
from mocap_preprocessor_node.errors import MocapError


def _knee(t, period=1.1):
    """A biphasic knee (rad): 15° loading wave at 15 %, 60° swing peak at 72 % of the cycle."""
    ph = (t / period) % 1.0
    return np.radians(5 + 15 * np.exp(-((ph - 0.15) / 0.07) ** 2) + 55 * np.exp(-((ph - 0.72) / 0.09) ** 2))


def test_despike_removes_isolated_spike_only():
    t = np.arange(300) / 100
    x = np.column_stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)])
    y = x.copy()
    y[100, 0] += 0.5
    out = pp.despike(y)
    # replaced by the running median: off by at most one sample's slope (2π/100), not 0.5
    assert abs(out[100, 0] - x[100, 0]) < 0.07
    np.testing.assert_allclose(np.delete(out, 100, axis=0), np.delete(y, 100, axis=0), atol=1e-12)


def test_knee_peaks_are_swing_peaks_not_loading_response():
    rate = 120.0
    t = np.arange(int(4.5 * 1.1 * rate)) / rate
    k = _knee(t)
    peaks = pp.find_knee_peaks(k, rate)
    expected = (np.arange(5) + 0.72) * 1.1
    expected = expected[expected < t[-1]]
    np.testing.assert_allclose(t[peaks], expected, atol=1.5 / rate)
    assert pp.estimate_period(k, rate) == pytest.approx(1.1, abs=0.02)


def test_no_walking_is_an_error():
    t = np.arange(500) / 100
    with pytest.raises(MocapError, match="no walking") as e:
        pp.find_knee_peaks(np.radians(5) + 0.01 * np.sin(t), 100.0, source="stand.bvh")
    assert e.value.step == "segment" and e.value.file == "stand.bvh"


def test_segment_and_choose_cycles():
    a = np.arange(100.0)[:, None]
    peaks = np.array([5, 25, 45, 65, 85])
    segs = pp.segment_cycles(a, peaks, 2)
    assert [s[0, 0] for s in segs] == [5, 45] and [len(s) for s in segs] == [40, 40]
    assert pp.segment_cycles(a, peaks, 5) == []
    with pytest.warns(pp.FewerCyclesWarning):
        assert pp.choose_cycles(4, 5, True, "f") == 4
    with pytest.raises(MocapError, match="only 4"):
        pp.choose_cycles(4, 5, False, "f")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pp.choose_cycles(7, 5, True, "f") == 5


def test_fourier_regularize_keeps_only_multiples_of_K():
    N, K = 400, 4
    n = np.arange(N)
    regular = 0.3 + np.sin(2 * np.pi * K * n / N) + 0.5 * np.cos(2 * np.pi * 2 * K * n / N)
    noise = 0.2 * np.sin(2 * np.pi * 3 * n / N) + 0.1 * np.sin(2 * np.pi * 7 * n / N)
    out = pp.fourier_regularize((regular + noise)[:, None], K)[:, 0]
    np.testing.assert_allclose(out, regular, atol=1e-9)
    # all K cycles are identical afterwards
    np.testing.assert_allclose(out[: N // K], out[N // K: 2 * N // K], atol=1e-9)
    assert pp.regular_mask(10, 5).tolist() == [True, False, False, False, False, True]


def test_symmetrize_pairs_half_a_cycle_apart_with_mirror_signs():
    K, N = 2, 200
    ph = 2 * np.pi * K * np.arange(N) / N
    names = ("lleg_joint_3", "rleg_joint_3", "lleg_joint_2", "rleg_joint_2", "body_joint_1")
    L_pitch = np.sin(ph)
    R_pitch = np.sin(ph - np.pi) + 0.2          # same gait half a cycle later, plus an offset
    L_roll = np.cos(ph)
    R_roll = -np.cos(ph - np.pi) * 0.8          # mirrored sign (roll), smaller amplitude
    waist = np.sin(2 * ph)
    seq = np.column_stack([L_pitch, R_pitch, L_roll, R_roll, waist])
    out = pp.symmetrize(seq, names, K)
    h = N / (2 * K)
    np.testing.assert_allclose(out[:, 0], np.sin(ph) + 0.1, atol=1e-9)      # offset shared
    np.testing.assert_allclose(out[:, 2], 0.9 * np.cos(ph), atol=1e-9)      # amplitude shared
    # afterwards right(t) = m · left(t − h) exactly
    np.testing.assert_allclose(out[:, 1], pp.shift_periodic(out[:, 0], -h), atol=1e-9)
    np.testing.assert_allclose(out[:, 3], -pp.shift_periodic(out[:, 2], -h), atol=1e-9)
    np.testing.assert_allclose(out[:, 4], waist)                            # unpaired: unchanged


def test_dtw_path_matches_numpy_reference():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(40, 3)), rng.normal(size=(45, 3))
    for w in (None, 8):
        pc, pn = pp.dtw_path(a, b, w), pp.dtw_numpy_path(a, b, w)
        cost = lambda p: float(((a[p[:, 0]] - b[p[:, 1]]) ** 2).sum())  # Eq. 1 along the path
        assert cost(pc) == pytest.approx(cost(pn), rel=1e-9)
        assert tuple(pc[0]) == (0, 0) and tuple(pc[-1]) == (39, 44)


@pytest.mark.parametrize("method", ["tree", "dba"])
def test_dtw_average_undoes_timing_jitter(method):
    """Copies of one cycle shape with warped timing and noise average back to the shape
    better than a plain point-by-point mean does."""
    rng = np.random.default_rng(0)
    L, K = 240, 2
    u = np.arange(L) / L
    shape = lambda x: np.column_stack([_knee(x * 1.1 * K), np.sin(2 * np.pi * K * x)])
    truth = shape(u)
    seqs = []
    for k in range(5):
        warp = u + 0.03 * np.sin(2 * np.pi * K * u + k)          # within-cycle timing changes
        seqs.append(shape(warp) + 0.005 * rng.normal(size=(L, 2)))
    avg = pp.dtw_average(seqs, method=method)
    mean = np.mean(seqs, axis=0)
    assert avg.shape == (L, 2)
    # the point-by-point mean blurs the swing peak; the DTW average keeps its height
    peak_err = lambda x: abs(x[:, 0].max() - truth[:, 0].max())
    assert peak_err(avg) < np.radians(1.5) < peak_err(mean)

    def aligned_rms(x):  # Eq. 1 after aligning to the truth
        p = pp.dtw_path(x, truth, 24)
        return np.sqrt(((x[p[:, 0]] - truth[p[:, 1]]) ** 2).mean())
    assert aligned_rms(avg) < 0.5 * aligned_rms(mean)


def test_match_robot_length_aligns_knee_peaks():
    K, n = 2, 110
    t_h = np.arange(K * n) / n * 1.1
    human = np.column_stack([_knee(t_h), np.sin(2 * np.pi * t_h / 1.1)])
    robot_t = np.arange(800) / 100.0                               # 5 cycles of 1.6 s
    robot_knee = 0.7 + 0.4 * np.exp(-(((robot_t / 1.6) % 1.0 - 0.3) / 0.1) ** 2)
    rp = pp.find_knee_peaks(robot_knee, 100.0)
    out = pp.match_robot_length(human, K, 0, robot_t, robot_knee, rp)
    assert out.shape == (800, 2)
    hp = pp.find_knee_peaks(out[:, 0], 100.0)
    np.testing.assert_allclose(robot_t[hp], robot_t[rp], atol=0.011)
    # the human knee peak value is preserved (linear interpolation of the same curve)
    assert np.degrees(out[:, 0].max()) == pytest.approx(np.degrees(human[:, 0].max()), abs=1.0)
