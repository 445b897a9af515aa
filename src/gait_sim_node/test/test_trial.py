"""Trial execution: stability of the initial gait, fall detection, validation, reproducibility."""
import dataclasses

import numpy as np
import pytest

from gait_sim_node import trial
from gait_sim_node.gait import CPGParams, cpg_gait
from gait_sim_node.model import ALL_JOINTS, WALKING_JOINTS, load_model
from gait_sim_node.trial import (PHASE_BLEND_IN, PHASE_BLEND_OUT, PHASE_CANDIDATE, PHASE_IDLE,
                                 NoiseConfig, TrialRunner, TrialTiming, validate_gait)


@pytest.fixture(scope="module")
def runner():
    return TrialRunner()


@pytest.fixture(scope="module")
def initial_20_cycles(runner):
    """The initial gait, 20 candidate cycles, on 10 noise seeds (one run each)."""
    cand = runner.initial_gait.repeat(20)
    return [runner.run(cand, repetitions=1, seed=s)[0] for s in range(10)]


def test_initial_gait_walks_20_cycles_on_10_seeds(runner, initial_20_cycles):
    spc = runner.initial_gait.samples_per_cycle
    for o in initial_20_cycles:
        assert not o.fell, f"seed {o.seed}: {o.fall_reason} at {o.fall_time:.2f} s"
        assert o.n_cycles == 20
        assert o.pressures.shape == (20 * spc, 4)
    # per-cycle progress: torso x at cycle boundaries of the candidate part
    for o in initial_20_cycles:
        c0 = _candidate_start(runner, o)
        x = o.torso[c0:c0 + 20 * spc + 1:spc, 0]
        assert np.all(np.diff(x) > 0.01), f"seed {o.seed}: per-cycle progress {np.diff(x)}"
        assert o.forward_distance > 0.5


def _candidate_start(runner, outcome):
    t = runner.timing
    rate = runner.control_rate
    spc = runner.initial_gait.samples_per_cycle
    return (int(round(t.settle * rate)) + int(round(t.ramp_in_cycles * spc))
            + int(round(t.lead_cycles * spc)) + int(round(t.blend_in_cycles * spc)))


def test_initial_gait_has_strong_lateral_swing(initial_20_cycles):
    """Measured torso swing vs a human's: lateral CoM excursion ~±2.5 cm for a 0.9 m leg,
    i.e. ~±0.6 cm scaled to the HOAP-2's 0.2 m leg; the initial gait swings > 3x that."""
    human_scaled = 0.025 * 0.2 / 0.9
    swings = np.array([o.lateral_swing for o in initial_20_cycles])
    assert np.all(swings > 3 * human_scaled), swings
    assert np.all(swings < 0.06)


def test_knees_stay_strongly_bent_in_simulation(runner):
    seen = []
    kl, kr = ALL_JOINTS.index("lleg_joint_4"), ALL_JOINTS.index("rleg_joint_4")

    def on_sample(s):
        if s.phase == PHASE_CANDIDATE:
            seen.append((s.qpos[kl], s.qpos[kr]))
    runner.run(runner.initial_gait.repeat(2), repetitions=1, seed=3, on_sample=on_sample)
    knees = np.degrees(np.array(seen))
    # human knee: ~5 deg at heel strike, ~20 deg mean over the cycle
    assert knees.min() > 40 and knees.mean() > 55


def test_pressures_alternate_between_feet(runner, initial_20_cycles):
    o = initial_20_cycles[0]
    P = o.pressures
    left, right = P[:, 0] + P[:, 1], P[:, 2] + P[:, 3]
    # single support phases exist on both sides: each foot is sometimes unloaded
    assert (left < 1.0).mean() > 0.1 and (right < 1.0).mean() > 0.1
    # and the total load is the body weight on average
    weight = float(runner.model.body_subtreemass[0]) * 9.81
    assert (left + right).mean() == pytest.approx(weight, rel=0.1)


def test_collapsed_knees_are_detected_as_a_fall():
    model = load_model()
    for name in ("lleg_joint_4", "rleg_joint_4"):
        a = model.actuator(name).id
        model.actuator_gainprm[a, 0] = 0.0      # knee servos without position gain
        model.actuator_biasprm[a, 1] = 0.0
    runner = TrialRunner(model=model)
    out = runner.run(runner.initial_gait.repeat(5), repetitions=2, seed=0)
    assert len(out) == 2
    for o in out:
        assert o.fell
        assert np.isfinite(o.fall_time) and o.fall_time < 3.0
        assert o.fall_reason
        assert o.n_cycles == 0 and len(o.pressures) == 0
        assert len(o.torso) == round(o.fall_time * runner.control_rate)   # aborted at the fall
    # block-wise fall checks (no callback) find the same sample as per-sample checks (callback)
    seen = []
    again = runner.run(runner.initial_gait.repeat(5), repetitions=1, seed=0, on_sample=seen.append)[0]
    assert again.fall_time == out[0].fall_time and again.fall_reason == out[0].fall_reason
    assert len(seen) == len(again.torso)                # nothing published after the fall


def test_phases_and_outcome_shapes(runner):
    cand = runner.initial_gait.repeat(5)
    phases = []
    out = runner.run(cand, repetitions=1, seed=5, on_sample=lambda s: phases.append(s.phase))[0]
    ph = np.array(phases)
    assert list(dict.fromkeys(ph.tolist())) == [PHASE_IDLE, PHASE_BLEND_IN, PHASE_CANDIDATE, PHASE_BLEND_OUT]
    assert (ph == PHASE_CANDIDATE).sum() == len(cand.times) == len(out.pressures)
    assert out.torso.shape == (len(ph), 3) and out.torso_times.shape == (len(ph),)
    assert out.pressure_times.shape == (len(out.pressures),)
    assert not out.fell and np.isnan(out.fall_time) and out.fall_reason == ""


def test_same_seed_same_result_and_noise_differs(runner):
    cand = runner.initial_gait.repeat(3)
    a = runner.run(cand, repetitions=2, seed=11)
    b = runner.run(cand, repetitions=2, seed=11)
    c = runner.run(cand, repetitions=1, seed=12)
    for x, y in zip(a, b):
        assert np.array_equal(x.pressures, y.pressures)
        assert np.array_equal(x.torso, y.torso)
        assert x.forward_distance == y.forward_distance
    assert not np.array_equal(a[0].torso, a[1].torso)       # repetitions are noisy
    assert not np.array_equal(a[0].torso, c[0].torso)


def test_should_stop_returns_completed_runs(runner):
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 5
    out = runner.run(runner.initial_gait.repeat(5), repetitions=3, seed=0, should_stop=stop)
    assert out == []


def test_targets_respect_velocity_and_range(runner):
    g = runner.initial_gait.repeat(5)
    jump = g.positions.copy()
    k = WALKING_JOINTS.index("lleg_joint_3")
    jump[len(jump) // 2:, k] -= 0.5          # a step change of 0.5 rad
    g2 = dataclasses.replace(g, positions=jump)
    targets, phase, sl = runner.schedule(g2)
    v = np.abs(np.diff(targets, axis=0)) * runner.control_rate
    assert v.max() <= 5.0 + 1e-9
    lim = runner.limits
    assert np.all(targets >= lim[:, 0] - 1e-12) and np.all(targets <= lim[:, 1] + 1e-12)
    assert sl.stop - sl.start == len(g.times)


# ------------------------------------------------------------------ validation
def _gait(**kw):
    g = cpg_gait(CPGParams(), 5)
    return dataclasses.replace(g, **kw)


def test_validate_accepts_initial():
    validate_gait(load_model(), cpg_gait(CPGParams(), 5), 100.0)


@pytest.mark.parametrize("mutate,match", [
    (lambda g: dict(joint_names=("lleg_joint_9",) + g.joint_names[1:]), "unknown joint name.*lleg_joint_9"),
    (lambda g: dict(joint_names=("lleg_joint_4",) + g.joint_names[1:]), "duplicate.*lleg_joint_4"),
    (lambda g: dict(positions=np.where(np.arange(21) == 4, np.nan, g.positions)), "NaN.*lleg_joint_4"),
    (lambda g: dict(positions=g.positions[:-7], times=g.times[:-7]), "wrong length"),
    (lambda g: dict(positions=g.positions[:, :20]), "shape"),
    (lambda g: dict(times=g.times[:-1]), "times has"),
    (lambda g: dict(positions=g.positions[:5], times=g.times[:5], cycle_period=0.05, n_cycles=1),
     "too few points"),
    (lambda g: dict(positions=g.positions + np.where(np.arange(21) == 4, 3.0, 0.0)),
     "out-of-limit.*lleg_joint_4"),
    (lambda g: dict(times=g.times * 2, cycle_period=g.cycle_period * 2), "Hz"),
    (lambda g: dict(n_cycles=0), "n_cycles"),
])
def test_validate_rejects(mutate, match):
    g = cpg_gait(CPGParams(), 5)
    bad = dataclasses.replace(g, **mutate(g))
    with pytest.raises(ValueError, match=match):
        validate_gait(load_model(), bad, 100.0)


def test_run_rejects_invalid_candidate(runner):
    g = cpg_gait(CPGParams(), 5)
    bad = dataclasses.replace(g, joint_names=("nope",) + g.joint_names[1:])
    with pytest.raises(ValueError, match="nope"):
        runner.run(bad, repetitions=1)


def test_candidate_with_joint_subset_is_completed_from_initial(runner):
    g = runner.initial_gait.repeat(2)
    sub = g.with_joints(WALKING_JOINTS[:13])      # legs + waist only
    out = runner.run(sub, repetitions=1, seed=2)[0]
    assert not out.fell


def test_real_webots_walk_walks_in_the_model(shared_dir):
    """Fidelity check (gait_sim_node.fidelity): the real robot's walk, accepted as the initial
    gait and played as recorded from its own first line, walks all five of its cycles without
    falling and covers ground at roughly its Webots pace (~0.2 m per 2.5 s cycle)."""
    from gait_sim_node.fidelity import evaluate
    r = evaluate(shared_dir / "hoap2" / "webots_walk_part.csv", seeds=3, playback_speed=1.0)
    assert r["walk_falls"] == 0, r
    assert 0.04 < r["speed"] < 0.1, r
    assert r["swing"] > 0.03, r             # the real walk sways strongly too


def test_noise_perturbs_model_only_during_a_run(runner):
    m = runner.model
    fric = m.geom_friction.copy()
    gain = m.actuator_gainprm.copy()
    seen = {}

    def on_sample(s):
        if not seen:
            seen["fric"] = m.geom_friction[m.geom("floor").id, 0]
            seen["gain"] = m.actuator_gainprm[:, 0].copy()
    runner.run(runner.initial_gait, repetitions=1, seed=7, on_sample=on_sample)
    assert seen["fric"] != fric[m.geom("floor").id, 0]           # friction noise applied ...
    assert not np.array_equal(seen["gain"], gain[:, 0])            # ... and servo-gain noise
    assert np.array_equal(m.geom_friction, fric)                   # restored afterwards
    assert np.array_equal(m.actuator_gainprm, gain)


def test_schedule_without_ramps_moves_smoothly_to_the_candidate(runner):
    """With ramps/blends off (recorded walks), the idle/settle phases glide to/from the
    candidate instead of jumping to its first/last sample."""
    r = TrialRunner(timing=TrialTiming.recorded_walk())
    g = r.initial_gait.repeat(2)
    shifted = dataclasses.replace(g, positions=g.positions + 0.2 * np.sign(g.positions.mean(0) + 1e-9) * 0.3)
    targets, phase, sl = r.schedule(shifted)
    step = np.abs(np.diff(targets, axis=0)).max()
    own = np.abs(np.diff(shifted.positions, axis=0)).max()   # the gait's own fastest change
    assert step <= own + 0.005                       # the 0.06 rad offset is not a jump
    assert np.allclose(targets[0], r.standing) and np.allclose(targets[-1], r.standing)
    assert np.allclose(targets[sl.start], np.clip(shifted.with_joints(ALL_JOINTS, fill=dict(zip(ALL_JOINTS, r.standing))).positions[0], r.ctrl_lo, r.ctrl_hi))


def test_clip_to_limits_makes_a_valid_gait():
    from gait_sim_node.trial import clip_to_limits
    m = load_model()
    g = cpg_gait(CPGParams(), 5)
    bad = dataclasses.replace(g, positions=g.positions * 3.0)
    with pytest.raises(ValueError, match="out-of-limit"):
        validate_gait(m, bad, 100.0)
    validate_gait(m, clip_to_limits(m, bad), 100.0)


def test_actuator_noise_has_the_configured_std_and_correlation_time():
    runner = TrialRunner(noise=NoiseConfig(actuator_tau=0.1))
    y = runner._actuator_noise(np.random.default_rng(3), (40000, 25))
    assert y.std() == pytest.approx(runner.noise.actuator_std, rel=0.05)
    white = TrialRunner()._actuator_noise(np.random.default_rng(3), (40000, 25))
    assert abs(np.corrcoef(white[:-1, 0], white[1:, 0])[0, 1]) < 0.03     # default: white
    lag = int(round(runner.noise.actuator_tau * runner.control_rate))   # one correlation time
    rho = np.mean([np.corrcoef(y[:-lag, j], y[lag:, j])[0, 1] for j in range(25)])
    assert rho == pytest.approx(np.exp(-1.0), abs=0.05)


# ----------------------------------------------------------------------------- ankle stabiliser
def test_stabilizer_names_and_gains_are_checked():
    assert trial.stabilizer_config("") is None and trial.stabilizer_config("none") is None
    assert isinstance(trial.stabilizer_config("ankle"), trial.StabilizerConfig)
    with pytest.raises(ValueError, match="unknown stabilizer 'hip'"):
        trial.stabilizer_config("hip")
    with pytest.raises(ValueError, match="gains"):
        trial.StabilizerConfig(k_p=-1.0)


# ------------------------------------------------------------------ sample_every
def _collapsed_knee_runner():
    model = load_model()
    for name in ("lleg_joint_4", "rleg_joint_4"):
        a = model.actuator(name).id
        model.actuator_gainprm[a, 0] = 0.0      # knee servos without position gain: falls in < 1 s
        model.actuator_biasprm[a, 1] = 0.0
    return TrialRunner(model=model)


@pytest.mark.parametrize("k", [2, 4, 7])
def test_sample_every_calls_back_every_kth_sample_with_its_exact_state(runner, k):
    cand = runner.initial_gait.repeat(2)
    every, sparse = [], []
    ref = runner.run(cand, repetitions=1, seed=4, on_sample=every.append)[0]
    out = runner.run(cand, repetitions=1, seed=4, on_sample=sparse.append, sample_every=k)[0]
    n = len(ref.torso)
    assert not ref.fell and len(every) == n
    assert [s.index for s in every] == list(range(n))
    want = sorted(set(range(0, n, k)) | {n - 1})            # every k-th sample and the last
    assert [s.index for s in sparse] == want
    dt = 1.0 / runner.control_rate
    for s in sparse:
        full = every[s.index]
        assert s.time == full.time == (s.index + 1) * dt
        assert s.repetition == 0 and s.phase == full.phase
        for f in ("qpos", "qvel", "torque", "pressures"):
            assert np.array_equal(getattr(s, f), getattr(full, f)), f
    # the callback does not change the outcome
    assert np.array_equal(out.pressures, ref.pressures) and np.array_equal(out.torso, ref.torso)
    assert out.lateral_swing == ref.lateral_swing and out.n_cycles == ref.n_cycles


@pytest.mark.parametrize("k", [1, 4])
def test_no_sample_after_a_fall_reaches_on_sample(k):
    r = _collapsed_knee_runner()
    seen = []
    out = r.run(r.initial_gait.repeat(5), repetitions=2, seed=0, on_sample=seen.append, sample_every=k)
    assert all(o.fell for o in out)
    for rep, o in enumerate(out):
        n_done = round(o.fall_time * r.control_rate)          # samples up to and including the fall
        assert n_done == len(o.torso)
        idx = [s.index for s in seen if s.repetition == rep]
        assert idx == list(range(0, n_done, k))                # nothing after the fall sample
        assert max(s.time for s in seen if s.repetition == rep) <= o.fall_time + 1e-12


@pytest.mark.parametrize("k", [1, 4])
def test_capture_holds_what_on_sample_sees_up_to_a_fall(k):
    r = _collapsed_knee_runner()
    seen = []
    cand = r.initial_gait.repeat(5)
    with_cb = r.run(cand, repetitions=2, seed=0, on_sample=seen.append, sample_every=k, capture=True)
    alone = r.run(cand, repetitions=2, seed=0, sample_every=k, capture=True)    # no callback at all
    for rep, (o, a) in enumerate(zip(with_cb, alone)):
        assert o.fell and a.fell
        n_done = round(o.fall_time * r.control_rate)
        mine = [s for s in seen if s.repetition == rep]
        for c in (o.captured, a.captured):
            assert list(c.index) == [s.index for s in mine] == list(range(0, n_done, k))
            np.testing.assert_array_equal(c.times, [s.time for s in mine])
            np.testing.assert_array_equal(c.phase, [s.phase for s in mine])
            for f in ("qpos", "qvel", "torque", "pressures", "base"):
                np.testing.assert_array_equal(getattr(c, f), np.array([getattr(s, f) for s in mine]), err_msg=f)
    assert r.run(cand, repetitions=1, seed=0)[0].captured is None                  # only on request


def test_outcomes_are_identical_for_sample_every_1_and_4(runner):
    cand = runner.initial_gait.repeat(3)
    for r, c in ((runner, cand), (_collapsed_knee_runner(), None)):
        c = c if c is not None else r.initial_gait.repeat(5)
        outs = {k: r.run(c, repetitions=2, seed=9, on_sample=lambda s: None, sample_every=k) for k in (1, 4)}
        outs[None] = r.run(c, repetitions=2, seed=9)                # no callback at all
        for a, b in zip(outs[1], outs[4]):
            for x in (b, outs[None][a.repetition]):
                assert np.array_equal(x.pressures, a.pressures) and np.array_equal(x.torso, a.torso)
                assert x.fell == a.fell and x.fall_reason == a.fall_reason
                assert x.fall_time == a.fall_time or (np.isnan(x.fall_time) and np.isnan(a.fall_time))
                assert x.n_cycles == a.n_cycles


def test_should_stop_with_sample_every_passes_on_what_ran(runner):
    seen, polls = [], []

    def stop():
        polls.append(1)
        return len(polls) >= 30           # 300 control samples into the run
    assert runner.run(runner.initial_gait.repeat(2), repetitions=2, seed=1, on_sample=seen.append,
                      should_stop=stop, sample_every=4) == []
    assert [s.index for s in seen] == list(range(0, 300, 4))


@pytest.mark.parametrize("bad", [0, -4, 2.5, True, "4", None])
def test_sample_every_is_validated(runner, bad):
    with pytest.raises(ValueError, match="sample_every"):
        runner.run(runner.initial_gait, repetitions=1, on_sample=lambda s: None, sample_every=bad)
