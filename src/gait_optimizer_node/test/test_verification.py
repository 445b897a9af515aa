"""The final gait's verification, shared by the action server and the experiment."""
import numpy as np

from gait_optimizer_node.optimizers import IterationRecord
from gait_optimizer_node.problem import Evaluation
from gait_optimizer_node.verification import VERIFY_CANDIDATES, verification_queue, verified_best


def _history(n):
    """n accepted iterations with alpha = k/100 on group 0 and similarity k/100, k = 1..n."""
    return [IterationRecord(iteration=k, evaluations=k, similarity=k / 100, alpha=np.r_[k / 100, np.zeros(10)],
                            delta_alpha=np.zeros(11), candidate_similarity=k / 100, candidate_stable=True,
                            accepted=True, candidates_evaluated=1) for k in range(1, n + 1)]


def _verify_below(limit, calls):
    def verify(alpha):
        calls.append(float(alpha[0]))
        ok = alpha[0] <= limit + 1e-12
        return Evaluation(stable=ok, reason="" if ok else "fell", falls=0 if ok else 1, min_regularity=1.0,
                          lateral_swing=[0.02] * 20)
    return verify


def test_queue_is_best_first_at_spaced_ranks_and_capped():
    hist = _history(40)
    queue = verification_queue(hist[-1].alpha, hist[-1].similarity, hist)
    # the result itself equals the last accepted gait, so it appears once
    assert [round(s * 100) for s, _ in queue] == [40, 39, 38, 36, 32, 24, 8][:VERIFY_CANDIDATES]
    assert len(verification_queue(hist[-1].alpha, 0.4, hist, max_tries=3)) == 3


def test_steps_back_to_the_best_gait_that_passes():
    hist = _history(40)
    calls = []
    v = verified_best(hist[-1].alpha, 0.40, hist, _verify_below(0.37, calls))
    assert v.stable and v.similarity == 0.36 and calls == [0.40, 0.39, 0.38, 0.36]
    assert "3 better gait(s) failed" in v.note


def test_none_passes_the_best_is_reported_unstable():
    hist = _history(5)
    calls = []
    v = verified_best(hist[-1].alpha, 0.05, hist, _verify_below(0.0, calls))
    assert not v.stable and v.similarity == 0.05 and len(v.tried) == len(calls) == 4
    assert "no accepted gait passed" in v.note


def test_nothing_accepted_verifies_the_initial_gait():
    calls = []
    v = verified_best(np.zeros(11), 0.0, [], _verify_below(0.0, calls))
    assert v.stable and v.similarity == 0.0 and calls == [0.0]
