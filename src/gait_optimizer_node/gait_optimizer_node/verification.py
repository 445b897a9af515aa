"""Verification of an optimisation's result on fresh noise, shared by the action server (run.py)
and the offline experiment, so that both report the same gait for the same history.

A gait that passed its evaluation(s) can still fall on new noise. The result of a run is therefore
the best accepted gait that also passes ``VERIFY_RUNS`` fresh-noise runs with no failed run. Plain
Python: the caller supplies ``verify(alpha) -> Evaluation`` (the graph's sim pool or the offline
evaluator).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from gait_optimizer_node.problem import Evaluation

#: Fresh-noise runs that verify the final gait (our choice: 20 runs at 0 failures is the product's bar).
VERIFY_RUNS = 20
#: Accepted gaits tried, best first, until one passes the verification.
VERIFY_CANDIDATES = 8


@dataclass
class Verified:
    """The verified result of a run.

    alpha: (G,) change factors of the gait returned; similarity: its Eq. 4; evaluation: its
    verification runs; note: what happened, for the result message; tried: (similarity, alpha,
    Evaluation) of every gait verified, in order; stable: whether ``alpha`` passed.
    """
    alpha: np.ndarray
    similarity: float
    evaluation: Evaluation
    note: str
    tried: list
    stable: bool


def verification_queue(best, similarity: float, history: Sequence, max_tries: int = VERIFY_CANDIDATES) -> list:
    """(similarity, alpha) of the gaits to verify, best first: the result, then the accepted gaits of
    ``history`` (IterationRecord list) from the last back, distinct, with similarity > 0, at ranks
    0, 1, 2, 4, 8, ... (neighbouring accepted gaits differ by one small step and tend to fail
    together; the spacing reaches the earlier, more robust ones within few tries)."""
    accepted = [(r.similarity, r.alpha) for r in reversed(list(history)) if r.accepted]
    distinct, seen = [], set()
    for s, a in [(similarity, best)] + accepted:
        a = np.asarray(a, dtype=float)
        key = tuple(np.round(a, 9))
        if key not in seen and s > 0:
            seen.add(key)
            distinct.append((float(s), a))
    ranks = sorted({0, 1} | {2 ** k for k in range(1, 12)})
    return [distinct[r] for r in ranks if r < len(distinct)][:max_tries]


def verified_best(best, similarity: float, history: Sequence, verify: Callable[[np.ndarray], Evaluation],
                  max_tries: int = VERIFY_CANDIDATES, runs: Optional[int] = None) -> Verified:
    """Verify the gaits of ``verification_queue`` in order and return the first that passes.

    If nothing was accepted, the initial gait (alpha 0) is verified and returned. If none passes,
    the best gait is returned with ``stable`` False and what its runs showed.
    """
    runs = VERIFY_RUNS if runs is None else int(runs)
    queue = verification_queue(best, similarity, history, max_tries)
    if not queue:
        zero = np.zeros_like(np.asarray(best, dtype=float))
        ev = verify(zero)
        return Verified(zero, 0.0, ev, "no candidate was accepted; the initial gait", [(0.0, zero, ev)],
                        bool(ev.stable))
    tried = []
    for s, a in queue:
        ev = verify(a)
        tried.append((s, a, ev))
        if ev.stable:
            note = f"verified on {len(ev.lateral_swing)} fresh runs"
            if len(tried) > 1:
                note += (f"; {len(tried) - 1} better gait(s) failed verification "
                         f"(similarity {tried[0][0]:.3f}: {tried[0][2].reason})")
            return Verified(a, s, ev, note, tried, True)
    s, a, ev = tried[0]
    return Verified(a, s, ev, f"no accepted gait passed {runs} fresh runs ({len(tried)} tried)", tried, False)
