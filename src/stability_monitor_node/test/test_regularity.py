"""Eq. 2 regularity ratio, run and trial verdicts (stability_monitor_node.regularity)."""
import math

import numpy as np
import pytest

from stability_monitor_node import regularity as reg


def test_regular_mask_is_eq2():
    m = reg.regular_mask(500, 5)
    assert m.shape == (251,)
    assert np.flatnonzero(m).tolist() == list(range(0, 251, 5))


@pytest.mark.parametrize("period_len,n_cycles", [(100, 5), (37, 5), (64, 4), (50, 7)])
def test_exactly_periodic_signal_is_regular(period_len, n_cycles):
    rng = np.random.default_rng(period_len)
    x = np.tile(rng.uniform(0, 30, period_len), n_cycles)
    r = reg.regularity_ratio(x, n_cycles)
    assert r > 1e6  # numerically no irregular amplitude (inf or round-off level)


def test_periodic_signal_with_noise_is_above_threshold(streams):
    rng = np.random.default_rng(1)
    p = np.tile(streams.stance_pattern(rng), (5, 1)) + rng.normal(0, 0.5, (500, 4))
    for k in range(4):
        assert reg.regularity_ratio(p[:, k], 5) > 1.0  # twice g


def test_white_noise_scores_about_one_over_n_minus_one():
    rng = np.random.default_rng(2)
    vals = [reg.regularity_ratio(17.0 + rng.normal(0, 3, 500), 5) for _ in range(50)]
    assert np.mean(vals) == pytest.approx(0.25, abs=0.03)
    assert max(vals) < 0.5  # the paper's g separates noise from gait


def test_dc_does_not_count():
    rng = np.random.default_rng(3)
    noise = rng.normal(0, 1, 500)
    # Adding a constant load changes only the DC bin: the ratio must not change.
    assert reg.regularity_ratio(noise + 100.0, 5) == pytest.approx(reg.regularity_ratio(noise, 5), rel=1e-9)


def test_one_off_spike_and_drifting_period_are_irregular():
    x = np.full(500, 17.0)
    x[213] += 40.0
    assert reg.regularity_ratio(x, 5) < 0.3
    t = np.arange(500) / 500
    chirp = 17 + 15 * np.sin(2 * np.pi * (3 + 4 * t) * t)  # the step frequency drifts
    assert reg.regularity_ratio(chirp, 5) < 0.5
    wrong = 17 + 15 * np.sin(2 * np.pi * 4.5 * t)            # 4.5 cycles instead of 5
    assert reg.regularity_ratio(wrong, 5) < 0.5


def test_scale_invariant_and_constant_is_inf():
    rng = np.random.default_rng(4)
    x = rng.normal(0, 1, 300) + np.tile(np.sin(np.linspace(0, 2 * np.pi, 60, endpoint=False)), 5)
    assert reg.regularity_ratio(3.7 * x, 5) == pytest.approx(reg.regularity_ratio(x, 5))
    assert math.isinf(reg.regularity_ratio(np.full(100, 5.0), 5))
    assert math.isinf(reg.regularity_ratio(np.zeros(100), 5))


def test_regularity_ratio_validates():
    with pytest.raises(ValueError, match="n_cycles"):
        reg.regularity_ratio(np.ones(100), 0)
    with pytest.raises(ValueError, match="samples"):
        reg.regularity_ratio(np.ones(9), 5)
    with pytest.raises(ValueError, match="NaN"):
        reg.regularity_ratio(np.r_[np.ones(99), np.nan], 5)


def _periodic(rng, noise=0.2):
    base = rng.uniform(0, 20, (100, 4))
    return np.tile(base, (5, 1)) + rng.normal(0, noise, (500, 4))


def test_run_verdict_threshold_logic():
    rng = np.random.default_rng(5)
    p = _periodic(rng)
    v = reg.run_verdict(p, 5, 0.5)
    assert v.stable and not v.fell and v.regularity.shape == (4,)
    assert v.min_regularity == pytest.approx(v.regularity.min())
    # Make one sensor (right back) noise: the minimum is that sensor, below g.
    p2 = p.copy()
    p2[:, 3] = np.abs(rng.normal(8, 6, 500))
    v2 = reg.run_verdict(p2, 5, 0.5)
    assert not v2.stable and v2.weakest_sensor == "right_back"
    assert "right_back" in v2.reason and "<" in v2.reason
    # The same run passes a lower threshold and fails a higher one: the decision is min >= g.
    g_pass = v2.min_regularity * 0.99
    g_fail = v2.min_regularity * 1.01
    assert reg.run_verdict(p2, 5, g_pass).stable
    assert not reg.run_verdict(p2, 5, g_fail).stable
    assert reg.run_verdict(p2, 5, v2.min_regularity).stable  # boundary: not below g


def test_run_verdict_fell_short_nonfinite_and_bad_threshold():
    v = reg.run_verdict(np.zeros((0, 4)), 5, 0.5, fell=True, fall_reason="torso below 0.15 m")
    assert v.fell and not v.stable and "torso" in v.reason and np.all(np.isnan(v.regularity))
    short = reg.run_verdict(np.ones((7, 4)), 5, 0.5)
    assert not short.stable and "7" in short.reason
    bad = np.ones((100, 4))
    bad[3, 2] = np.nan
    assert not reg.run_verdict(bad, 5).stable
    for g in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="threshold"):
            reg.run_verdict(bad, 5, g)
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        reg.run_verdict(np.ones((100, 3)), 5)


def test_trial_verdict_logic():
    rng = np.random.default_rng(6)
    good = [reg.run_verdict(_periodic(rng), 5, 0.5) for _ in range(3)]
    t = reg.trial_verdict(good)
    assert t.stable and t.runs == 3 and t.falls == 0 and not t.fell
    assert t.min_regularity == pytest.approx(min(r.min_regularity for r in good))
    np.testing.assert_allclose(t.regularity, np.min([r.regularity for r in good], axis=0))

    noisy = _periodic(rng)
    noisy[:, 0] = np.abs(rng.normal(8, 6, 500))
    one_bad = good + [reg.run_verdict(noisy, 5, 0.5)]
    t2 = reg.trial_verdict(one_bad)
    assert not t2.stable and t2.falls == 0 and "run 3" in t2.reason

    fell = good[:1] + [reg.run_verdict(None, 5, 0.5, fell=True, fall_reason="tipped over")] + good[1:]
    t3 = reg.trial_verdict(fell)
    assert not t3.stable and t3.fell and t3.falls == 1 and t3.runs == 4
    assert "1/4 runs fell" in t3.reason and "tipped over" in t3.reason
    # Regularity over the runs that did not fall only.
    assert t3.min_regularity == pytest.approx(t.min_regularity)

    empty = reg.trial_verdict([])
    assert not empty.stable and empty.runs == 0
