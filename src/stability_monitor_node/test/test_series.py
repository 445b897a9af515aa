"""Run / trial verdicts from FootPressureSeries-like messages (stability_monitor_node.series)."""
import dataclasses
import math

import numpy as np
import pytest

from stability_monitor_node.regularity import regularity_ratio, run_verdict
from stability_monitor_node.series import (PHASE_BLEND_IN, PHASE_CANDIDATE, RunSeries, TrialBook,
                                           series_from_columns, series_problem)


def _feed_all(book, series):
    return [e for s in series for e in book.feed(s)]


def test_stable_trial_gives_run_verdicts_then_the_trial_verdict(streams):
    book = TrialBook()
    events = _feed_all(book, streams.trial_series("ok", ["regular", "regular"], np.random.default_rng(0)))
    assert [(e.trial_id, e.repetition, e.verdict.stable) for e in events] == [
        ("ok", 0, True), ("ok", 1, True), ("ok", -1, True)]
    assert events[-1].runs == 2 and events[-1].falls == 0
    assert book.open_trials == []


def test_verdicts_equal_the_offline_functions(streams):
    """The monitor judges exactly what the offline path judges: run_verdict(pressures, n_cycles)."""
    s = streams.run_series("t", 0, "regular", np.random.default_rng(1), last=True)
    v = TrialBook().feed(s)[0].verdict
    ref = run_verdict(s.pressures, s.n_cycles, 0.5)
    np.testing.assert_array_equal(v.regularity, ref.regularity)
    assert v.reason == ref.reason
    assert v.regularity[0] == regularity_ratio(s.pressures[:, 0], 5)


def test_a_fall_and_an_irregular_run_make_the_trial_unstable(streams):
    rng = np.random.default_rng(2)
    ev = _feed_all(TrialBook(), streams.trial_series("fall", ["regular", "fell"], rng))
    assert ev[1].verdict.fell and not ev[1].verdict.stable and "torso tilt" in ev[1].verdict.reason
    assert math.isnan(ev[1].verdict.min_regularity)
    assert not ev[2].verdict.stable and ev[2].falls == 1
    ev = _feed_all(TrialBook(), streams.trial_series("wobbly", ["noisy"], rng))
    assert not ev[0].verdict.stable and ev[0].verdict.min_regularity < 0.5 and not ev[0].verdict.fell
    ev = _feed_all(TrialBook(), streams.trial_series("early", ["fell_early"], rng))
    assert ev[0].verdict.fell and not ev[1].verdict.stable


def test_only_candidate_phase_samples_are_judged(streams):
    s = streams.run_series("p", 0, "regular", np.random.default_rng(3), last=True)
    junk = np.full((40, 4), 99.0)
    with_blend = dataclasses.replace(
        s, stamps=np.concatenate([np.arange(40) * 0.001, s.stamps]),
        phase=np.concatenate([np.full(40, PHASE_BLEND_IN), s.phase]),
        pressures=np.vstack([junk, s.pressures]))
    a, b = TrialBook().feed(s)[0].verdict, TrialBook().feed(with_blend)[0].verdict
    np.testing.assert_array_equal(a.regularity, b.regularity)


def test_early_close_counts_completed_runs_and_missing_series(streams):
    rng = np.random.default_rng(4)
    book = TrialBook()
    first = streams.run_series("c", 0, "regular", rng, runs_in_trial=4)
    assert [e.repetition for e in book.feed(first)] == [0]
    close = RunSeries("c", -1, 1, True, np.zeros(0), np.zeros(0, int), np.zeros((0, 4)), stamp=9.0)
    ev = book.feed(close)
    assert [(e.repetition, e.verdict.stable, e.runs) for e in ev] == [(-1, True, 1)]
    # a close announcing a run whose series never came: that run counts unstable
    book.feed(streams.run_series("d", 0, "regular", rng, runs_in_trial=2))
    ev = book.feed(dataclasses.replace(close, trial_id="d", runs_in_trial=2))
    assert not ev[0].verdict.stable and "no series received" in ev[0].verdict.reason
    # cancelled before any run: "no runs"
    ev = book.feed(dataclasses.replace(close, trial_id="e", runs_in_trial=0))
    assert ev[0].runs == 0 and not ev[0].verdict.stable


def test_duplicates_and_closed_trials_are_ignored(streams):
    book = TrialBook()
    series = streams.trial_series("dup", ["regular", "regular"], np.random.default_rng(5))
    assert len(book.feed(series[0])) == 1
    assert book.feed(series[0]) == []            # the same run again: no second verdict
    assert len(book.feed(series[1])) == 2
    assert book.feed(series[1]) == [] and book.feed(series[0]) == []   # trial closed


def test_threshold_and_cycles_fallback(streams):
    s = streams.run_series("g", 0, "regular", np.random.default_rng(6), last=True)
    book = TrialBook(threshold=1e6)
    ev = book.feed(s)
    assert not ev[0].verdict.stable and ev[0].verdict.threshold == 1e6 and ev[1].verdict.threshold == 1e6
    # n_cycles == 0 in the series: the book's own n_cycles is Eq. 2's n
    book = TrialBook(n_cycles=4)
    v = book.feed(dataclasses.replace(s, trial_id="h", n_cycles=0))[0].verdict
    assert v.regularity[1] == regularity_ratio(s.pressures[:, 1], 4)


@pytest.mark.parametrize("mutate, words", [
    (lambda s: s.pressures.__setitem__((10, 2), np.nan), "non-finite foot pressure"),
    (lambda s: s.pressures.__setitem__((3, 0), np.inf), "non-finite foot pressure"),
    (lambda s: s.stamps.__setitem__(5, np.nan), "non-finite stamps"),
    (lambda s: s.stamps.__setitem__(5, 0.0), "stamps not increasing"),
    (lambda s: s.phase.__setitem__(0, 7), "unknown phase"),
])
def test_malformed_series_is_refused_and_counted_unstable(streams, mutate, words):
    s = streams.run_series("bad", 0, "regular", np.random.default_rng(7), last=True)
    mutate(s)
    assert words in series_problem(s)
    ev = TrialBook().feed(s)
    assert ev[0].verdict.reason.startswith("series refused") and words in ev[0].verdict.reason
    assert not ev[0].verdict.stable and not ev[1].verdict.stable     # the trial still closes


def test_columns_of_different_lengths_are_refused():
    s, problem = series_from_columns("m", 0, 1, True, np.arange(10) * 0.01, np.full(10, PHASE_CANDIDATE),
                                     [np.ones(10), np.ones(10), np.ones(9), np.ones(10)], n_cycles=5)
    assert "different lengths" in problem and "right_front 9" in problem
    ev = TrialBook().feed(s, problem)
    assert "series refused" in ev[0].verdict.reason and not ev[1].verdict.stable
    ok, none = series_from_columns("m", 0, 1, True, np.arange(10) * 0.01, np.full(10, PHASE_CANDIDATE),
                                   [np.ones(10)] * 4)
    assert none is None and series_problem(ok) is None and ok.pressures.shape == (10, 4)


def test_unattributable_series_raise(streams):
    s = streams.run_series("x", 0, "regular", np.random.default_rng(8))
    with pytest.raises(ValueError, match="trial_id"):
        TrialBook().feed(dataclasses.replace(s, trial_id=""))
    with pytest.raises(ValueError, match="repetition"):
        TrialBook().feed(dataclasses.replace(s, repetition=-2))
    assert "runs_in_trial" in series_problem(dataclasses.replace(s, repetition=3))
