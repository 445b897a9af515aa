"""Run / trial assembly from a FootPressure-like stream (stability_monitor_node.tracker)."""
import numpy as np
import pytest

from stability_monitor_node.tracker import PressureSample, TrialTracker, resample_uniform


def feed_all(tracker, samples):
    events = []
    for s in samples:
        events += tracker.feed(PressureSample(**s))
    return events


def test_stable_trial(streams):
    rng = np.random.default_rng(0)
    ev = feed_all(TrialTracker(), streams.trial_samples("t1", ["regular"] * 3, rng))
    assert [(e.trial_id, e.repetition) for e in ev] == [("t1", 0), ("t1", 1), ("t1", 2), ("t1", -1)]
    assert all(e.verdict.stable for e in ev)
    assert ev[-1].runs == 3 and ev[-1].falls == 0
    assert ev[-1].verdict.min_regularity == pytest.approx(min(e.verdict.min_regularity for e in ev[:3]))


def test_a_fall_makes_the_trial_unstable(streams):
    rng = np.random.default_rng(1)
    ev = feed_all(TrialTracker(), streams.trial_samples("t2", ["regular", "fell", "regular", "fell_early"], rng))
    runs = [e for e in ev if e.repetition >= 0]
    assert [e.verdict.fell for e in runs] == [False, True, False, True]
    assert "candidate" in runs[1].verdict.reason and "blend-in" in runs[3].verdict.reason
    trial = ev[-1]
    assert trial.repetition == -1 and not trial.verdict.stable
    assert trial.falls == 2 and trial.runs == 4 and trial.verdict.fell


def test_irregular_run_makes_the_trial_unstable(streams):
    rng = np.random.default_rng(2)
    ev = feed_all(TrialTracker(threshold=0.5), streams.trial_samples("t3", ["regular", "noisy"], rng))
    assert ev[0].verdict.stable and not ev[1].verdict.stable and not ev[1].verdict.fell
    assert ev[1].verdict.min_regularity < 0.5 <= ev[0].verdict.min_regularity
    assert not ev[-1].verdict.stable and ev[-1].falls == 0 and "run 1" in ev[-1].verdict.reason


def test_only_candidate_phase_is_judged(streams):
    rng = np.random.default_rng(3)
    samples = streams.trial_samples("t4", ["regular"], rng)
    # Garbage in blend-in / blend-out must not matter.
    for s in samples:
        if s["phase"] in (1, 3):
            s["pressures"] = rng.normal(0, 50, 4)
    ev = feed_all(TrialTracker(), samples)
    assert ev[0].verdict.stable and ev[-1].verdict.stable


def test_new_trial_id_closes_an_open_trial_and_missing_runs_count(streams):
    rng = np.random.default_rng(4)
    a = streams.trial_samples("a", ["regular", "regular"], rng, close=False)
    b = streams.trial_samples("b", ["regular"], rng)
    ev = feed_all(TrialTracker(), a + b)
    ids = [(e.trial_id, e.repetition) for e in ev]
    assert ids == [("a", 0), ("a", 1), ("a", -1), ("b", 0), ("b", -1)]
    assert ev[2].verdict.stable and "close sample not received" in ev[2].verdict.reason
    # The close sample announces 3 runs but only 1 was seen: unstable.
    c = streams.trial_samples("c", ["regular"], rng)
    c[-1]["repetition"] = 3
    ev = feed_all(TrialTracker(), c)
    assert ev[-1].runs == 3 and not ev[-1].verdict.stable and "no samples" in ev[-1].verdict.reason


def test_lost_run_end_and_late_samples(streams):
    rng = np.random.default_rng(5)
    s = streams.trial_samples("d", ["regular", "regular"], rng)
    first_end = next(k for k, x in enumerate(s) if x["run_end"])
    del s[first_end]                       # run 0's run_end sample was dropped
    s.append(dict(s[10]))                  # a late duplicate of a closed trial: ignored
    ev = feed_all(TrialTracker(), s)
    assert [(e.trial_id, e.repetition) for e in ev] == [("d", 0), ("d", 1), ("d", -1)]
    assert not ev[0].verdict.stable and "run end not received" in ev[0].verdict.reason
    assert ev[1].verdict.stable and not ev[2].verdict.stable


def test_idle_samples_without_trial_are_ignored(streams):
    tr = TrialTracker()
    assert tr.feed(PressureSample("", 0, 0, np.ones(4), 0.0, run_end=True)) == []
    assert tr.trial_id is None


def test_lost_candidate_samples_are_interpolated(streams):
    rng = np.random.default_rng(6)
    s = streams.trial_samples("e", ["regular"], rng)
    cand = [k for k, x in enumerate(s) if x["phase"] == 2]
    for k in sorted(rng.choice(cand[1:-1], 12, replace=False), reverse=True):
        del s[k]
    ev = feed_all(TrialTracker(), s)
    assert ev[0].verdict.stable and "12 lost samples interpolated" in ev[0].verdict.reason


def test_resample_uniform():
    t = np.array([0.0, 0.01, 0.02, 0.04, 0.05])
    x = np.column_stack([t * 100, -t])
    out, missing = resample_uniform(t, x)
    assert missing == 1 and out.shape == (6, 2)
    np.testing.assert_allclose(out[:, 0], np.arange(6.0), atol=1e-9)
    same, m0 = resample_uniform(t[:3], x[:3])
    assert m0 == 0 and same.shape == (3, 2)


def test_divergence_marks_run_fallen(streams):
    rng = np.random.default_rng(7)
    s = streams.trial_samples("f", ["regular"], rng)
    tr = TrialTracker()
    ev = []
    for k, x in enumerate(s):
        if k == 100:
            tr.mark_diverged("simulation diverged: non-finite joint state")
        ev += tr.feed(PressureSample(**x))
    assert ev[0].verdict.fell and "diverged" in ev[0].verdict.reason
    assert not ev[-1].verdict.stable and ev[-1].falls == 1


def test_threshold_and_cycles_are_used(streams):
    rng = np.random.default_rng(8)
    s = streams.trial_samples("g", ["regular"], rng)
    ev = feed_all(TrialTracker(threshold=1e9), s)
    assert not ev[0].verdict.stable and ev[0].verdict.threshold == 1e9
    # Judged as 4 cycles, a five-cycle signal is not regular.
    ev4 = feed_all(TrialTracker(n_cycles=4), streams.trial_samples("h", ["regular"], rng))
    assert not ev4[0].verdict.stable


def test_run_end_without_candidate_samples_is_unstable_not_an_error(streams):
    tr = TrialTracker()
    ev = tr.feed(PressureSample("x", 0, 1, np.ones(4), 0.0))
    ev += tr.feed(PressureSample("x", 0, 3, np.ones(4), 0.01, run_end=True))
    assert len(ev) == 1 and not ev[0].verdict.stable and "0 candidate-phase samples" in ev[0].verdict.reason


def test_sim_style_marker_and_cancelled_run(streams):
    """gait_sim_node's protocol: run_end is an extra sample repeating the last one; a cancelled
    run has no run_end and is not counted by the close sample."""
    rng = np.random.default_rng(9)
    s = streams.run_samples("s", 0, "regular", rng)
    s[-1]["run_end"] = False
    s.append(dict(s[-1], run_end=True))                       # marker = copy of the last sample
    fall = streams.run_samples("s", 1, "fell", rng)
    fall[-1]["run_end"] = False
    fall[-1]["fell"] = False
    fall.append(dict(fall[-1], run_end=True, fell=True))      # marker of a fall in phase 2
    cancelled = streams.run_samples("s", 2, "regular", rng)[:300]
    close = dict(trial_id="s", repetition=2, phase=0, pressures=np.zeros(4),
                 stamp=cancelled[-1]["stamp"] + 0.01, run_end=True, fell=False)
    ev = feed_all(TrialTracker(), s + fall + cancelled + [close])
    assert [(e.repetition, e.verdict.stable, e.verdict.fell) for e in ev] == [
        (0, True, False), (1, False, True), (-1, False, True)]
    assert ev[-1].runs == 2 and ev[-1].falls == 1
    assert "lost" not in ev[0].verdict.reason
