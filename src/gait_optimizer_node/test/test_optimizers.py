"""The optimisers against a cheap deterministic stability stand-in (gait_optimizer_node.optimizers).

Stand-in: a candidate is "stable" iff it lies in a known feasible region (a box alpha <= limit,
or a half-space), so every claim (improvement, constraint, determinism, rate decrease,
cancellation) can be checked exactly.
"""
import numpy as np
import pytest

from gait_optimizer_node import optimizers as opt
from gait_optimizer_node.similarity import similarity

G = 11
WEIGHTS = np.linspace(1.0, 3.0, G)
LIMIT = np.linspace(0.25, 0.85, G)
COR = np.full((G, G), 0.3) + 0.7 * np.eye(G)


class BoxStability:
    """stable iff alpha <= limit componentwise; logs every call (list of candidate arrays)."""

    def __init__(self, limit=LIMIT):
        self.limit = np.asarray(limit, dtype=float)
        self.calls = []

    def stable(self, a):
        return bool(np.all(a <= self.limit + 1e-12))

    def __call__(self, cands):
        self.calls.append([np.array(c) for c in cands])
        return [self.stable(c) for c in cands]

    @property
    def all_candidates(self):
        return [c for call in self.calls for c in call]


def _make(method, **kw):
    kw.setdefault("seed", 3)
    if method == "correlation":
        kw.setdefault("cor_robot", COR)
        kw.setdefault("cor_human", COR)
    return opt.make_optimizer(method, WEIGHTS, **kw)


@pytest.mark.parametrize("method", opt.METHODS)
def test_improves_similarity_and_respects_constraint(method):
    stab = BoxStability()
    records = []
    res = _make(method, batch_size=2).optimize(stab, max_iterations=150, callback=records.append)
    # Cor moves every correlated group at once, so the tightest box edge (0.25) stops it early.
    assert res.similarity > (0.02 if method == "correlation" else 0.1)
    assert res.similarity == pytest.approx(similarity(res.alpha, WEIGHTS))
    assert stab.stable(res.alpha)
    assert res.evaluations == len(stab.all_candidates) == records[-1].evaluations
    # Every gait the optimiser ever stood on was evaluated and found stable.
    stable_seen = [c for c in stab.all_candidates if stab.stable(c)]
    for rec in records:
        if rec.accepted:
            assert any(np.allclose(rec.alpha, c) for c in stable_seen)
        assert stab.stable(rec.alpha)
    # Similarity of the current gait never decreases.
    sims = [r.similarity for r in records]
    assert all(b >= a - 1e-12 for a, b in zip(sims, sims[1:]))
    # All candidates stay within [0, 1].
    allc = np.array(stab.all_candidates)
    assert allc.min() >= 0.0 and allc.max() <= 1.0


@pytest.mark.parametrize("method", opt.METHODS)
def test_same_seed_same_result_other_seed_differs(method):
    a = _make(method, seed=11).optimize(BoxStability(), max_iterations=40)
    b = _make(method, seed=11).optimize(BoxStability(), max_iterations=40)
    c = _make(method, seed=12).optimize(BoxStability(), max_iterations=40)
    np.testing.assert_array_equal(a.alpha, b.alpha)
    assert a.evaluations == b.evaluations
    assert [r.candidate_similarity for r in a.history] == pytest.approx(
        [r.candidate_similarity for r in b.history], nan_ok=True)
    # A different seed takes a different path (not necessarily a different end point).
    assert ([r.alpha.tolist() for r in a.history] != [r.alpha.tolist() for r in c.history])


@pytest.mark.parametrize("method", ["single_component", "correlation", "hill_climbing",
                                    "policy_gradient"])
def test_unconstrained_reaches_human_and_clips_at_one(method):
    stab = BoxStability(limit=np.ones(G))  # everything in [0, 1] is stable
    res = _make(method, convergence_threshold=0.0).optimize(stab, max_iterations=2000)
    assert res.similarity > 0.97
    assert res.alpha.max() <= 1.0 and res.alpha.min() >= 0.0
    allc = np.array(stab.all_candidates)
    assert allc.max() <= 1.0
    if method == "single_component":
        assert res.similarity == pytest.approx(1.0) and res.converged
        np.testing.assert_allclose(res.alpha, 1.0)


def _always_unstable(cands):
    return [False] * len(cands)


@pytest.mark.parametrize("method,start", [("single_component", 0.05), ("correlation", 0.1),
                                          ("hill_climbing", 0.1), ("policy_gradient", 0.1)])
def test_delta_alpha_halves_after_five_failures(method, start):
    kw = dict(seed=0, convergence_threshold=0.0)
    if method == "correlation":
        kw.update(cor_robot=np.ones((1, 1)), cor_human=np.ones((1, 1)))
    o = opt.make_optimizer(method, np.ones(1), **kw)  # one group: every failure hits it
    res = o.optimize(_always_unstable, max_iterations=12)
    d = [float(r.delta_alpha[0]) for r in res.history]
    assert d[:4] == [start] * 4
    assert d[4:9] == [start / 2] * 5
    assert d[9] == start / 4
    assert res.similarity == 0.0 and np.all(res.alpha == 0.0)
    assert not any(r.accepted for r in res.history)


def test_failure_counter_resets_on_success():
    # One group, stable up to 0.2: SC takes 4 steps of 0.05, then fails 5 times -> halve.
    stab = BoxStability(limit=[0.2])
    o = opt.make_optimizer("single_component", np.ones(1), seed=0, convergence_threshold=0.0)
    res = o.optimize(stab, max_iterations=9)
    assert [r.accepted for r in res.history] == [True] * 4 + [False] * 5
    assert res.history[7].delta_alpha[0] == 0.05
    assert res.history[8].delta_alpha[0] == 0.025
    assert res.alpha[0] == pytest.approx(0.2)


@pytest.mark.parametrize("method", opt.METHODS)
def test_always_unstable_terminates_at_initial_gait(method):
    res = _make(method).optimize(_always_unstable, max_iterations=100000)
    assert res.converged and not res.cancelled
    assert res.similarity == 0.0
    assert res.iterations < 100000


def test_hill_climbing_batches_in_priority_order_and_takes_first_stable():
    stab = BoxStability()
    records = []
    o = _make("hill_climbing", batch_size=3, candidates=10)
    res = o.optimize(stab, max_iterations=30, callback=records.append)
    k = 0
    for rec in records:
        calls = stab.calls[k:k + (rec.candidates_evaluated + 2) // 3]
        k += len(calls)
        flat = [c for call in calls for c in call]
        assert all(len(call) <= 3 for call in calls)
        assert len(flat) == rec.candidates_evaluated
        sims = [similarity(c, WEIGHTS) for c in flat]
        assert all(b <= a + 1e-12 for a, b in zip(sims, sims[1:]))  # queue order
        prev = records[rec.iteration - 2].similarity if rec.iteration > 1 else 0.0
        assert all(s > prev for s in sims)  # only better candidates are simulated
        if rec.accepted:
            verdicts = [stab.stable(c) for c in flat]
            first = verdicts.index(True)
            np.testing.assert_allclose(rec.alpha, flat[first])
            assert all(not v for v in verdicts[:first])
            # Only the final batch may hold candidates after the accepted one.
            assert len(flat) - first <= 3
    assert k == len(stab.calls)
    assert res.similarity > 0


def test_policy_gradient_evaluates_all_d_then_the_step():
    stab = BoxStability()
    o = _make("policy_gradient", candidates=7)
    o.optimize(stab, max_iterations=3)
    assert len(stab.calls[0]) == 7
    assert all(len(c) in (1, 7) for c in stab.calls)


def test_policy_gradient_gradient_estimate():
    o = opt.PolicyGradientOptimizer(np.ones(2), seed=0)
    o.alpha = np.array([0.5, 0.5])
    o.current_similarity = similarity(o.alpha, o.weights)
    cands = np.array([[0.6, 0.5], [0.4, 0.5], [0.5, 0.6], [0.5, 0.4], [0.5, 0.5]])
    # Group 0: raising it is stable and helps; group 1: raising it is unstable.
    stable = [True, True, False, True, True]
    d = o.gradient(cands, stable)
    # Group 0: Avg+ = 0.055, Avg- = -0.045 (Avg0 = -0.015): delta = 0.1.
    assert d[0] == pytest.approx(0.1)
    # Group 1: Avg+ = 0 (unstable), Avg- = -0.045, Avg0 = (0.055 - 0.045 + 0) / 3 is the
    # largest -> delta_1 = 0.
    assert d[1] == 0.0
    # One-sided difference on a bound: at alpha = 0 the "-" samples clip to 0.
    o.alpha = np.array([0.0, 0.5])
    o.current_similarity = similarity(o.alpha, o.weights)
    cands = np.array([[0.1, 0.5], [0.0, 0.5], [0.0, 0.6]])
    d = o.gradient(cands, [True, True, True])
    prog = [similarity(c, o.weights) - o.current_similarity for c in cands]
    assert d[0] == pytest.approx(prog[0] - np.mean(prog[1:]))


@pytest.mark.parametrize("method", opt.METHODS)
def test_cancel_by_callback_returns_best_so_far(method):
    stab = BoxStability()
    seen = []

    def cb(rec):
        seen.append(rec)
        return rec.iteration < 6

    res = _make(method).optimize(stab, max_iterations=100, callback=cb)
    assert res.cancelled and not res.converged
    assert res.iterations == 6 == len(seen)
    np.testing.assert_array_equal(res.alpha, seen[-1].alpha)
    assert stab.stable(res.alpha)


def test_cancel_mid_iteration_by_should_stop_and_by_exception():
    stab = BoxStability()
    n = {"calls": 0}

    def stop():
        return len(stab.calls) >= 7

    res = _make("hill_climbing", batch_size=1).optimize(stab, max_iterations=100, should_stop=stop)
    assert res.cancelled
    assert len(stab.calls) == 7
    assert stab.stable(res.alpha)
    assert res.similarity == pytest.approx(similarity(res.alpha, WEIGHTS))

    def raising(cands):
        n["calls"] += 1
        if n["calls"] > 4:
            raise opt.OptimizationCancelled()
        return [bool(np.all(c <= LIMIT)) for c in cands]

    res2 = _make("single_component").optimize(raising, max_iterations=100)
    assert res2.cancelled and res2.iterations == 4 and res2.evaluations == 4


def test_max_evaluations_budget():
    stab = BoxStability()
    res = _make("policy_gradient", candidates=5).optimize(stab, max_iterations=100, max_evaluations=20)
    assert not res.cancelled
    assert "max_evaluations" in res.stop_reason
    assert 20 <= res.evaluations < 20 + 5


def test_convergence_threshold_stops_when_gain_is_small():
    stab = BoxStability()
    res = _make("single_component", convergence_threshold=0.05, convergence_window=5).optimize(
        stab, max_iterations=10000)
    assert res.converged and "convergence_threshold" in res.stop_reason
    sims = [0.0] + [r.similarity for r in res.history]
    assert sims[-1] - sims[-6] < 0.05


@pytest.mark.parametrize("kw,name", [
    (dict(delta_alpha=0.0), "delta_alpha"), (dict(delta_alpha=1.5), "delta_alpha"),
    (dict(delta_alpha=-0.1), "delta_alpha"), (dict(candidates=0), "candidates"),
    (dict(step_size=0.0), "step_size"), (dict(step_size=-1.0), "step_size"),
    (dict(batch_size=0), "batch_size"), (dict(bogus=1), "bogus"),
])
@pytest.mark.parametrize("method", ["hill_climbing", "policy_gradient", "single_component"])
def test_invalid_parameters_raise_naming_them(method, kw, name):
    with pytest.raises(ValueError, match=name):
        _make(method, **kw)


def test_unknown_method_and_missing_correlation():
    with pytest.raises(ValueError, match="unknown method"):
        opt.make_optimizer("gradient_descent", WEIGHTS)
    with pytest.raises(ValueError, match="cor_robot"):
        opt.make_optimizer("correlation", WEIGHTS)
    with pytest.raises(ValueError, match="cor_robot"):
        opt.make_optimizer("correlation", WEIGHTS, cor_robot=np.eye(3), cor_human=np.eye(3))


def test_paper_defaults():
    assert _make("single_component").delta_alpha0 == 0.05
    assert _make("correlation").delta_alpha0 == 0.1
    hc = _make("hill_climbing")
    assert (hc.delta_alpha0, hc.candidates) == (0.1, 10)
    pg = _make("policy_gradient")
    assert (pg.delta_alpha0, pg.candidates, pg.step_size) == (0.1, 25, 0.2)
    assert pg.max_failures == 5 and pg.decrease_factor == 0.5
    # None means "default" (how the action server forwards 0-valued goal fields).
    assert _make("policy_gradient", candidates=None, step_size=None).candidates == 25


def test_halfspace_region_correlation_and_cma():
    # A non-box feasible region: stable iff alpha . c <= 1.5.
    c = np.linspace(0.2, 1.0, G)
    calls = []

    def ev(cands):
        calls.extend(cands)
        return [float(np.dot(a, c)) <= 1.5 for a in cands]

    for method in ("correlation", "cma_es"):
        res = _make(method).optimize(ev, max_iterations=80)
        assert float(np.dot(res.alpha, c)) <= 1.5
        assert res.similarity > 0.05


class FlakyStability(BoxStability):
    """Box stability, except that each candidate in ``flaky`` passes only its first evaluation
    (a gait that survives five noisy runs once by luck)."""

    def __init__(self, flaky, limit=LIMIT):
        super().__init__(limit)
        self.flaky = [np.asarray(f, float) for f in flaky]
        self.seen = []

    def stable(self, a):
        for f in self.flaky:
            if np.allclose(a, f):
                first = not any(np.allclose(a, s) for s in self.seen)
                self.seen.append(np.array(a))
                return first
        return super().stable(a)


@pytest.mark.parametrize("method", opt.METHODS)
def test_confirmations_zero_is_the_unconfirmed_algorithm(method):
    a = _make(method, batch_size=2).optimize(BoxStability(), max_iterations=40)
    b = _make(method, batch_size=2, confirmations=0).optimize(BoxStability(), max_iterations=40)
    assert np.array_equal(a.alpha, b.alpha) and a.evaluations == b.evaluations


@pytest.mark.parametrize("method", opt.METHODS)
def test_a_candidate_that_fails_its_confirmation_is_never_accepted(method):
    # the first stable candidate each method stands on, found without confirmations
    records = []
    _make(method, batch_size=2).optimize(BoxStability(), max_iterations=40, callback=records.append)
    first = next(r.alpha for r in records if r.accepted)
    # the same candidate, now stable only on its first evaluation
    stab = FlakyStability([first])
    records = []
    res = _make(method, batch_size=2, confirmations=1).optimize(stab, max_iterations=40,
                                                                callback=records.append)
    assert any(np.allclose(c, first) for c in stab.all_candidates), "the flaky candidate was not proposed"
    assert not any(r.accepted and np.allclose(r.alpha, first) for r in records)
    assert not np.allclose(res.alpha, first)
    # every accepted gait was evaluated at least twice (once plus its confirmation), both stable
    for r in records:
        if r.accepted:
            assert sum(np.allclose(r.alpha, c) for c in stab.all_candidates) >= 2
    # confirmations are evaluations: the budget counts them
    assert res.evaluations == len(stab.all_candidates)


def test_confirmations_out_of_range_raise_naming_them():
    with pytest.raises(ValueError, match="confirmations"):
        _make("hill_climbing", confirmations=-1)
