"""The gait optimisers of Wehner & Bennewitz (2011) plus CMA-ES, under a stability constraint.

Plain Python + numpy (+ ``cma`` for CMA-ES), no rclpy. Every optimiser searches the change
factors alpha (G,) of the joint groups (G = 11 for the HOAP-2, ``similarity.JOINT_GROUPS``),
each in [0, 1], starting from the initial robot gait (alpha = 0, assumed stable), to maximise
Eq. 4 similarity ``sum_g w_g alpha_g^2 / sum_g w_g`` (``similarity.similarity``) subject to
the candidate gait being stable. Stability is not known here: the caller supplies

    evaluate(candidates: list[np.ndarray (G,)]) -> list[bool]      # True = stable

which generates each gait (Eq. 3), runs it in simulation and asks the stability monitor. A
list may be evaluated in parallel on several sim workers; the optimisers hand over as many
independent candidates at once as their algorithm allows (HC: ``batch_size`` at a time, in
priority-queue order; PG: all D; CMA-ES: the whole population; SC and Cor are sequential by
nature: one candidate per iteration).

Common rules (METHOD.md, and our choices where it is silent):
- alpha is clipped to [0, 1] after every change.
- The accepted ("current") gait only ever moves to a candidate that was evaluated stable and
  whose similarity is higher, so the current alpha is always the best stable result so far and
  is what a cancelled or finished run returns.
- Change-rate decrease: after ``max_failures`` (5, "five attempts") consecutive failed attempts
  the affected change rate is multiplied by ``decrease_factor`` (0.5, halved). SC counts per
  joint group, Cor per pivot joint r, HC/PG per iteration (all rates at once). A success resets
  the counter.
- Convergence (our choice of the paper's "gain in similarity falls below a threshold"): stop
  when the similarity gained over the last ``convergence_window`` iterations is below
  ``convergence_threshold`` (0 disables this test), when the similarity reaches 1, or when no
  move is left because every change rate fell below ``min_delta_alpha``.
- Cancellation: ``callback(record)`` returning ``False``, ``should_stop()`` returning true
  (checked before every iteration and every ``evaluate`` call), or ``evaluate`` raising
  ``OptimizationCancelled`` stop the run; the result holds the best stable alpha so far and
  ``cancelled=True``.
- Randomness comes only from a ``numpy.random.Generator`` seeded with ``seed`` at the start of
  every ``optimize`` call: the same seed and the same ``evaluate`` give the same result.

Iteration = one proposal round: SC/Cor one candidate; HC one set of D sampled candidates
(evaluated in queue order until the first stable better one); PG D candidates + the gradient
step; CMA-ES one generation.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional, Sequence

import numpy as np

from gait_optimizer_node.similarity import GROUP_NAMES, similarity as _similarity

Evaluate = Callable[[list], list]

_EPS = 1e-12


class OptimizationCancelled(Exception):
    """Raised by an ``evaluate`` callback (or internally) to abort the optimisation."""


class _BudgetExhausted(Exception):
    pass


@dataclasses.dataclass
class IterationRecord:
    """What happened in one iteration (for feedback, recording and plots).

    Attributes:
        iteration: 1-based iteration number.
        evaluations: stability evaluations (candidates judged) so far, cumulative.
        similarity: Eq. 4 of the current (accepted, stable) gait after this iteration.
        alpha: current change factors, (G,), [0, 1] (a copy).
        delta_alpha: current change rates, (G,) (CMA-ES: the per-coordinate sampling std).
        candidate_similarity: Eq. 4 of the accepted candidate, or of the candidate judged last
            if none was accepted; NaN if no candidate was judged this iteration.
        candidate_stable: stability of that candidate (False if none was judged).
        accepted: the current gait moved this iteration.
        candidates_evaluated: stability evaluations spent in this iteration.
    """
    iteration: int
    evaluations: int
    similarity: float
    alpha: np.ndarray
    delta_alpha: np.ndarray
    candidate_similarity: float
    candidate_stable: bool
    accepted: bool
    candidates_evaluated: int


@dataclasses.dataclass
class OptimizationResult:
    """The best stable gait found.

    Attributes:
        method: optimiser name (one of ``METHODS``).
        alpha: best stable change factors, (G,).
        similarity: its Eq. 4 similarity.
        iterations: iterations completed.
        evaluations: stability evaluations spent.
        converged: stopped by the convergence rule (not by budget or cancellation).
        cancelled: stopped by callback / should_stop / OptimizationCancelled.
        stop_reason: human-readable reason.
        history: one ``IterationRecord`` per completed iteration.
        group_names: names of the alpha entries.
    """
    method: str
    alpha: np.ndarray
    similarity: float
    iterations: int
    evaluations: int
    converged: bool
    cancelled: bool
    stop_reason: str
    history: list
    group_names: tuple


@dataclasses.dataclass
class _Step:
    accepted: bool
    candidate_similarity: float = math.nan
    candidate_stable: bool = False


def _check_unit_interval(value, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and 0.0 < v <= 1.0):
        raise ValueError(f"{name} must be in (0, 1], got {value!r}")
    return v


def _check_int_at_least(value, name: str, low: int) -> int:
    if isinstance(value, bool) or int(value) != value or int(value) < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


class BaseOptimizer:
    """Shared machinery: validation, budget, cancellation, convergence, records.

    Args:
        weights: Eq. 4 weights per joint group, (G,), rad^2 (``similarity.group_weights``).
        delta_alpha: initial change rate (equal for all groups), (0, 1]; None = paper default.
        seed: seed of the numpy Generator.
        batch_size: candidates handed to ``evaluate`` at once where the algorithm allows a
            choice (HC); set it to the number of sim workers. >= 1.
        convergence_threshold: minimum similarity gain over ``convergence_window`` iterations,
            >= 0; 0 disables the gain test.
        convergence_window: iterations of the gain test (None = the method's default:
            SC and Cor max_failures * G (55), HC/PG/CMA-ES 3 * max_failures (15), i.e. long
            enough for the change rates to be decreased before giving up).
        max_failures: consecutive failures before a change rate is decreased, >= 1 (paper: 5).
        decrease_factor: multiplier of a decreased change rate, in (0, 1) (0.5 = halve).
        min_delta_alpha: change rates below this are exhausted, >= 0.
        initial_alpha: start point, (G,), in [0, 1], must be stable; None = zeros (the robot's
            own gait).
        similarity_fn: optional ``alpha (G,) -> Eq. 4`` replacing the closed form (used when the
            executed trajectory is not Eq. 3 itself, e.g. with the balance filter).
        group_names: names of the groups (default ``similarity.GROUP_NAMES`` when G = 11).
        confirmations: further evaluations, each on fresh noise, that a candidate judged stable
            must also pass before it is accepted as the new gait, >= 0 (0 = the paper: one
            evaluation decides). It tightens the acceptance, never loosens it: a gait that passes
            five noisy runs once can still fall on new noise, and every later step builds on it.
            Confirmations count toward ``max_evaluations``.
    """

    method = ""
    default_delta_alpha = 0.1

    def __init__(self, weights, *, delta_alpha: Optional[float] = None, seed: int = 0,
                 batch_size: int = 1, convergence_threshold: float = 1e-3,
                 convergence_window: Optional[int] = None, max_failures: int = 5,
                 decrease_factor: float = 0.5, min_delta_alpha: float = 1e-3,
                 initial_alpha=None, group_names: Optional[Sequence[str]] = None,
                 similarity_fn: Optional[Callable[[np.ndarray], float]] = None,
                 confirmations: int = 0):
        w = np.asarray(weights, dtype=float).reshape(-1)
        if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0) or not w.sum() > 0:
            raise ValueError("weights must be finite, >= 0 and not all zero (one per joint group)")
        self.weights = w
        self.n_groups = int(w.size)
        self.delta_alpha0 = _check_unit_interval(
            self.default_delta_alpha if delta_alpha is None else delta_alpha, "delta_alpha")
        self.seed = int(seed)
        self.batch_size = _check_int_at_least(batch_size, "batch_size", 1)
        ct = float(convergence_threshold)
        if not (math.isfinite(ct) and ct >= 0):
            raise ValueError(f"convergence_threshold must be >= 0, got {convergence_threshold!r}")
        self.convergence_threshold = ct
        self.max_failures = _check_int_at_least(max_failures, "max_failures", 1)
        self.convergence_window = _check_int_at_least(
            self._default_window() if convergence_window is None else convergence_window,
            "convergence_window", 1)
        df = float(decrease_factor)
        if not 0.0 < df < 1.0:
            raise ValueError(f"decrease_factor must be in (0, 1), got {decrease_factor!r}")
        self.decrease_factor = df
        md = float(min_delta_alpha)
        if not (math.isfinite(md) and md >= 0):
            raise ValueError(f"min_delta_alpha must be >= 0, got {min_delta_alpha!r}")
        self.min_delta_alpha = md
        if initial_alpha is None:
            a0 = np.zeros(self.n_groups)
        else:
            a0 = np.asarray(initial_alpha, dtype=float).reshape(-1)
            if a0.shape != (self.n_groups,) or not np.all(np.isfinite(a0)) \
                    or np.any(a0 < 0) or np.any(a0 > 1):
                raise ValueError(f"initial_alpha must be {self.n_groups} values in [0, 1]")
        self.initial_alpha = a0
        if group_names is None:
            group_names = GROUP_NAMES if self.n_groups == len(GROUP_NAMES) else \
                tuple(f"group_{k}" for k in range(self.n_groups))
        if len(group_names) != self.n_groups:
            raise ValueError(f"group_names has {len(group_names)} names for {self.n_groups} groups")
        self.group_names = tuple(group_names)
        self._similarity_fn = similarity_fn
        self.confirmations = _check_int_at_least(confirmations, "confirmations", 0)

    # ---- overridable -----------------------------------------------------------------
    def _default_window(self) -> int:
        # Three change-rate decreases without progress (HC, PG, CMA-ES): the gain test must not
        # fire while halving Δα could still find a stable step.
        return 3 * self.max_failures

    def _reset(self) -> None:
        """Per-run state (called at the start of ``optimize``)."""
        self.delta = np.full(self.n_groups, self.delta_alpha0)

    def _exhausted(self) -> bool:
        return bool(np.all(self.delta < self.min_delta_alpha))

    def _iterate(self) -> _Step:
        raise NotImplementedError

    def _delta_report(self) -> np.ndarray:
        return self.delta.copy()

    # ---- helpers for subclasses ------------------------------------------------------
    def similarity(self, alpha) -> float:
        """Eq. 4 of ``alpha`` (G,): the closed form with this optimiser's weights, or
        ``similarity_fn(alpha)`` when given (the explicit Eq. 4 of a filtered trajectory)."""
        if self._similarity_fn is not None:
            return float(self._similarity_fn(np.asarray(alpha, dtype=float)))
        return _similarity(alpha, self.weights)

    def _evaluate(self, candidates: list) -> list:
        if self._should_stop is not None and self._should_stop():
            raise OptimizationCancelled()
        if self._max_evaluations is not None and self.evaluations >= self._max_evaluations:
            raise _BudgetExhausted()
        batch = [np.clip(np.asarray(c, dtype=float), 0.0, 1.0).copy() for c in candidates]
        out = self._evaluate_fn(batch)
        out = [bool(x) for x in out]
        if len(out) != len(batch):
            raise ValueError(f"evaluate returned {len(out)} verdicts for {len(batch)} candidates")
        self.evaluations += len(batch)
        self._iter_evaluations += len(batch)
        return out

    def _confirmed(self, alpha) -> bool:
        """True if ``alpha``, just judged stable, also passes ``confirmations`` more evaluations
        (one ``evaluate`` call, so they run in parallel on the sim workers)."""
        if self.confirmations == 0:
            return True
        return all(self._evaluate([alpha] * self.confirmations))

    def _accept(self, alpha) -> None:
        self.alpha = np.clip(np.asarray(alpha, dtype=float), 0.0, 1.0).copy()
        self.current_similarity = self.similarity(self.alpha)

    # ---- the loop --------------------------------------------------------------------
    def optimize(self, evaluate: Evaluate, max_iterations: int = 100,
                 callback: Optional[Callable[[IterationRecord], Optional[bool]]] = None,
                 should_stop: Optional[Callable[[], bool]] = None,
                 max_evaluations: Optional[int] = None) -> OptimizationResult:
        """Run until convergence, ``max_iterations``, ``max_evaluations`` or cancellation.

        Args:
            evaluate: ``evaluate(list of alpha (G,)) -> list[bool]`` stability per candidate.
            max_iterations: iteration budget, >= 1.
            callback: called with an ``IterationRecord`` after every iteration; returning
                ``False`` (not None) cancels.
            should_stop: polled before every iteration and every evaluate call; true cancels.
            max_evaluations: optional budget of stability evaluations (checked before each
                evaluate call, so a batch may overshoot it by at most batch size - 1).
        Returns:
            ``OptimizationResult`` with the best stable alpha found.
        """
        max_iterations = _check_int_at_least(max_iterations, "max_iterations", 1)
        if max_evaluations is not None:
            max_evaluations = _check_int_at_least(max_evaluations, "max_evaluations", 1)
        self._evaluate_fn = evaluate
        self._should_stop = should_stop
        self._max_evaluations = max_evaluations
        self.rng = np.random.default_rng(self.seed)
        self.evaluations = 0
        self.alpha = self.initial_alpha.copy()
        self.current_similarity = self.similarity(self.alpha)
        self._reset()
        history: list[IterationRecord] = []
        sims = [self.current_similarity]
        converged = cancelled = False
        reason = f"reached max_iterations={max_iterations}"
        iteration = 0
        while iteration < max_iterations:
            if self.current_similarity >= 1.0 - 1e-12:
                converged, reason = True, "similarity reached 1 (the human gait is stable)"
                break
            if self._exhausted():
                converged, reason = True, (f"every change rate fell below min_delta_alpha="
                                           f"{self.min_delta_alpha:g}: no move left")
                break
            if should_stop is not None and should_stop():
                cancelled, reason = True, "cancelled"
                break
            self._iter_evaluations = 0
            try:
                step = self._iterate()
            except OptimizationCancelled:
                cancelled, reason = True, "cancelled"
                break
            except _BudgetExhausted:
                reason = f"reached max_evaluations={max_evaluations}"
                break
            iteration += 1
            record = IterationRecord(
                iteration=iteration, evaluations=self.evaluations,
                similarity=self.current_similarity, alpha=self.alpha.copy(),
                delta_alpha=self._delta_report(), candidate_similarity=float(step.candidate_similarity),
                candidate_stable=bool(step.candidate_stable), accepted=bool(step.accepted),
                candidates_evaluated=self._iter_evaluations)
            history.append(record)
            sims.append(self.current_similarity)
            if callback is not None and callback(record) is False:
                cancelled, reason = True, "cancelled by callback"
                break
            w = self.convergence_window
            if self.convergence_threshold > 0 and len(sims) > w \
                    and sims[-1] - sims[-1 - w] < self.convergence_threshold:
                converged = True
                reason = (f"similarity gain {sims[-1] - sims[-1 - w]:.3g} over the last {w} "
                          f"iterations < convergence_threshold={self.convergence_threshold:g}")
                break
        return OptimizationResult(
            method=self.method, alpha=self.alpha.copy(), similarity=self.current_similarity,
            iterations=iteration, evaluations=self.evaluations, converged=converged,
            cancelled=cancelled, stop_reason=reason, history=history,
            group_names=self.group_names)

    # ---- shared by HC and PG ---------------------------------------------------------
    def _fail_all(self) -> None:
        """Count one failed iteration; after max_failures decrease every rate."""
        self._failures += 1
        if self._failures >= self.max_failures:
            self.delta = self.delta * self.decrease_factor
            self._step_scale *= self.decrease_factor
            self._failures = 0

    def _sample_moves(self, n: int) -> np.ndarray:
        """n candidates, each alpha_i moved by -Δα_i, 0 or +Δα_i (uniformly), clipped: (n, G)."""
        moves = self.rng.integers(-1, 2, size=(n, self.n_groups))
        return np.clip(self.alpha[None, :] + moves * self.delta[None, :], 0.0, 1.0)


class SingleComponentOptimizer(BaseOptimizer):
    """Single component sampling (SC).

    Each iteration picks one joint group i uniformly at random among those that can still move
    (alpha_i < 1, Δα_i >= min_delta_alpha, weight > 0: a zero-weight group's robot and human
    trajectories are identical, so changing it changes nothing) and proposes
    alpha_i += Δα_i (clipped to 1). Only increases are proposed: similarity grows with every
    alpha_i, so a decrease can never be an improvement. Stable -> kept; otherwise refused and,
    after ``max_failures`` consecutive refusals on group i, Δα_i is halved. Paper: Δα = 0.05.
    """

    method = "single_component"
    default_delta_alpha = 0.05

    def _default_window(self) -> int:
        # One decrease on every group needs max_failures refusals per group.
        return self.max_failures * self.n_groups

    def _reset(self) -> None:
        super()._reset()
        self._failures = np.zeros(self.n_groups, dtype=int)

    def _eligible(self) -> np.ndarray:
        return np.flatnonzero((self.alpha < 1.0 - _EPS) & (self.delta >= self.min_delta_alpha)
                              & (self.weights > 0))

    def _exhausted(self) -> bool:
        return self._eligible().size == 0

    def _iterate(self) -> _Step:
        eligible = self._eligible()
        i = int(eligible[self.rng.integers(eligible.size)])
        cand = self.alpha.copy()
        cand[i] = min(1.0, cand[i] + self.delta[i])
        s = self.similarity(cand)
        stable = self._evaluate([cand])[0] and self._confirmed(cand)
        if stable:
            self._accept(cand)
            self._failures[i] = 0
        else:
            self._failures[i] += 1
            if self._failures[i] >= self.max_failures:
                self.delta[i] *= self.decrease_factor
                self._failures[i] = 0
        return _Step(accepted=stable, candidate_similarity=s, candidate_stable=stable)


class CorrelationOptimizer(BaseOptimizer):
    """Correlation-based sampling (Cor).

    Each iteration picks a pivot joint group r at random; for every group i
    c_i = (1 - α_i)|Cor_rob[r, i]| + α_i |Cor_hum[r, i]| and α̂_i = α_i + Δα_r c_i (clipped).
    Stable -> kept. Our choice for "decrease Δα after repeated failures on the same r": the
    change rate belongs to the pivot r (Δα_r scales the whole proposal built around r) and is
    halved after ``max_failures`` consecutive failures with that pivot. With equal initial
    rates this is exactly METHOD.md's α_i + Δα_i c until the first decrease; halving only
    Δα_i of the pivot's own entry would leave the rest of the failing proposal unchanged.
    Pivots whose proposal is no move (all affected α at 1) or whose rate is exhausted are not
    drawn. Paper: Δα = 0.1.

    Args (beyond ``BaseOptimizer``):
        cor_robot, cor_human: (G, G) correlation matrices of the robot's initial gait and of
            the human gait (``similarity.correlation_matrix``); absolute values are used.
    """

    method = "correlation"
    default_delta_alpha = 0.1

    def __init__(self, weights, cor_robot, cor_human, **kwargs):
        super().__init__(weights, **kwargs)
        G = self.n_groups
        mats = []
        for name, m in (("cor_robot", cor_robot), ("cor_human", cor_human)):
            a = np.asarray(m, dtype=float)
            if a.shape != (G, G) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be a finite ({G}, {G}) matrix, got shape {a.shape}")
            mats.append(np.abs(a))
        self.cor_robot, self.cor_human = mats

    def _default_window(self) -> int:
        return self.max_failures * self.n_groups

    def _reset(self) -> None:
        super()._reset()
        self._failures = np.zeros(self.n_groups, dtype=int)

    def _proposal(self, r: int) -> np.ndarray:
        c = (1.0 - self.alpha) * self.cor_robot[r] + self.alpha * self.cor_human[r]
        return np.clip(self.alpha + self.delta[r] * c, 0.0, 1.0)

    def _eligible(self) -> list:
        cur = self.current_similarity
        return [r for r in range(self.n_groups)
                if self.delta[r] >= self.min_delta_alpha
                and self.similarity(self._proposal(r)) > cur + _EPS]

    def _exhausted(self) -> bool:
        return not self._eligible()

    def _iterate(self) -> _Step:
        eligible = self._eligible()
        r = eligible[int(self.rng.integers(len(eligible)))]
        cand = self._proposal(r)
        s = self.similarity(cand)
        stable = self._evaluate([cand])[0] and self._confirmed(cand)
        if stable:
            self._accept(cand)
            self._failures[r] = 0
        else:
            self._failures[r] += 1
            if self._failures[r] >= self.max_failures:
                self.delta[r] *= self.decrease_factor
                self._failures[r] = 0
        return _Step(accepted=stable, candidate_similarity=s, candidate_stable=stable)


class HillClimbingOptimizer(BaseOptimizer):
    """Hill climbing (HC) with a priority queue.

    Each iteration samples D candidates (each α_i moved by -Δα_i, 0 or +Δα_i, clipped;
    duplicates and the current point dropped), sorts them by Eq. 4 similarity (highest first)
    and keeps only those better than the current gait: worse ones could never become the new
    start, so they are not simulated. Stability is evaluated in that order, ``batch_size``
    candidates per ``evaluate`` call (parallel sim workers); the first stable candidate in queue
    order becomes the new start and the rest of the queue is dropped. An iteration with no
    stable better candidate is a failure; after ``max_failures`` consecutive failures all Δα
    are halved. Paper: Δα = 0.1, D = 10.
    """

    method = "hill_climbing"
    default_delta_alpha = 0.1
    default_candidates = 10

    def __init__(self, weights, *, candidates: Optional[int] = None, **kwargs):
        super().__init__(weights, **kwargs)
        self.candidates = _check_int_at_least(
            self.default_candidates if candidates is None else candidates, "candidates", 1)

    def _reset(self) -> None:
        super()._reset()
        self._failures = 0
        self._step_scale = 1.0

    def _queue(self, cands: np.ndarray) -> list:
        """Unique candidates better than the current gait, best first: list of (sim, alpha)."""
        seen = set()
        items = []
        cur = self.current_similarity
        for c in cands:
            key = tuple(np.round(c, 12))
            if key in seen:
                continue
            seen.add(key)
            s = self.similarity(c)
            if s > cur + _EPS:
                items.append((s, c))
        # Stable sort: ties keep sampling order, so the order is a function of the seed only.
        order = sorted(range(len(items)), key=lambda k: -items[k][0])
        return [items[k] for k in order]

    def _iterate(self) -> _Step:
        queue = self._queue(self._sample_moves(self.candidates))
        last = _Step(accepted=False)
        for start in range(0, len(queue), self.batch_size):
            batch = queue[start:start + self.batch_size]
            verdicts = self._evaluate([c for _, c in batch])
            for (s, c), ok in zip(batch, verdicts):
                if ok and self._confirmed(c):
                    self._accept(c)
                    self._failures = 0
                    return _Step(accepted=True, candidate_similarity=s, candidate_stable=True)
            last = _Step(accepted=False, candidate_similarity=batch[-1][0], candidate_stable=False)
        self._fail_all()
        return last


class PolicyGradientOptimizer(BaseOptimizer):
    """Policy gradient (PG), after Kohl & Stone.

    Each iteration samples D candidates as in HC (each α_i moved by -Δα_i, 0, +Δα_i, clipped)
    and evaluates ALL of them (one ``evaluate`` call with D candidates). A candidate's progress
    is its Eq. 4 similarity minus the current one, 0 if unstable. For each group i the progress
    values are averaged by the sign of the candidate's actual change of α_i (after clipping,
    our choice: at α_i = 0 a "-Δα" sample did not move α_i, so it belongs to the 0 bin) into
    Avg_i^+, Avg_i^0, Avg_i^-; an empty +/- bin takes the value Avg_i^0 (one-sided difference,
    our choice; with only one filled bin δ_i = 0). δ_i = 0 if Avg_i^0 > Avg_i^+ and Avg_i^0 > Avg_i^-, else Avg_i^+ - Avg_i^-.
    The step is α' = clip(α + η δ/|δ|) (|δ| the Euclidean norm), where components of δ that
    point out of [0, 1] from a bound α_i already sits on are zeroed first (projected gradient,
    our choice: otherwise saturated groups eat the unit step and clipping wastes it).

    Our choices where METHOD.md is silent: the stepped gait α' is itself a new, unevaluated gait,
    so it is evaluated (one more evaluation) and accepted only if stable and better than the
    current gait; otherwise (or if δ = 0) the iteration is a failure. After ``max_failures``
    consecutive failures Δα is halved and so is the step length η (a fixed η could never get
    closer than η to the stability boundary). Paper: Δα = 0.1, D = 25, η = 0.2.
    """

    method = "policy_gradient"
    default_delta_alpha = 0.1
    default_candidates = 25
    default_step_size = 0.2

    def __init__(self, weights, *, candidates: Optional[int] = None,
                 step_size: Optional[float] = None, **kwargs):
        super().__init__(weights, **kwargs)
        self.candidates = _check_int_at_least(
            self.default_candidates if candidates is None else candidates, "candidates", 1)
        eta = float(self.default_step_size if step_size is None else step_size)
        if not (math.isfinite(eta) and eta > 0):
            raise ValueError(f"step_size must be > 0, got {step_size!r}")
        self.step_size = eta

    def _reset(self) -> None:
        super()._reset()
        self._failures = 0
        self._step_scale = 1.0

    def gradient(self, cands: np.ndarray, stable: Sequence[bool]) -> np.ndarray:
        """δ (G,) from candidates (D, G) and their stability (D,) around the current alpha."""
        cur = self.current_similarity
        progress = np.array([self.similarity(c) - cur if ok else 0.0
                             for c, ok in zip(cands, stable)])
        change = cands - self.alpha[None, :]
        sign = np.where(change > _EPS, 1, np.where(change < -_EPS, -1, 0))
        delta = np.zeros(self.n_groups)
        for i in range(self.n_groups):
            avg = {s: (float(progress[sign[:, i] == s].mean()) if np.any(sign[:, i] == s) else None)
                   for s in (1, 0, -1)}
            a0 = avg[0]
            # An empty +/- bin (alpha_i on a bound, or few samples) is replaced by Avg0: the
            # one-sided difference Avg+ - Avg0 (or Avg0 - Avg-) then estimates the slope.
            plus = avg[1] if avg[1] is not None else a0
            minus = avg[-1] if avg[-1] is not None else a0
            if plus is None or minus is None:
                continue  # only one bin filled: no slope information
            if a0 is not None and a0 > plus and a0 > minus:
                continue  # standing still looks best for this group
            delta[i] = plus - minus
        return delta

    def _iterate(self) -> _Step:
        cands = self._sample_moves(self.candidates)
        stable = self._evaluate(list(cands))
        delta = self.gradient(cands, stable)
        # Projected step (our choice): a component pushing against a bound it already sits on
        # would be clipped away anyway and would only shrink the useful part of the unit step.
        delta[((self.alpha >= 1.0 - _EPS) & (delta > 0)) | ((self.alpha <= _EPS) & (delta < 0))] = 0.0
        norm = float(np.linalg.norm(delta))
        if not norm > 0:
            self._fail_all()
            return _Step(accepted=False)
        new = np.clip(self.alpha + self.step_size * self._step_scale * delta / norm, 0.0, 1.0)
        s = self.similarity(new)
        if not s > self.current_similarity + _EPS:
            self._fail_all()
            return _Step(accepted=False, candidate_similarity=s, candidate_stable=False)
        ok = self._evaluate([new])[0] and self._confirmed(new)
        if ok:
            self._accept(new)
            self._failures = 0
        else:
            self._fail_all()
        return _Step(accepted=ok, candidate_similarity=s, candidate_stable=ok)


class CMAESOptimizer(BaseOptimizer):
    """CMA-ES (``cma`` library) under the same stability constraint (beyond the paper).

    Minimises f(α) = -similarity(α) for stable candidates; an unstable candidate gets the
    penalty f = 1 + |α - α_best| (worse than every stable one, since -similarity >= -1, and
    ranked by its distance from the best stable point so the search distribution is pulled
    back toward the feasible region instead of toward the human gait). Bounds [0, 1] via
    cma's BoundTransform; sigma0 = ``delta_alpha`` (default 0.1); population = ``candidates``
    (default 8, our choice: every generation is 4 rounds of 2 sim workers), all evaluated in one
    ``evaluate`` call. The current gait is the best
    stable candidate seen. cma draws from numpy's global generator, reseeded by cma from a
    seed drawn from our Generator at the start of ``optimize`` (deterministic per seed).
    Converged also when cma's own stop criteria fire (tolx, tolfun, ...).
    """

    method = "cma_es"
    default_delta_alpha = 0.1
    default_candidates = 8

    def __init__(self, weights, *, candidates: Optional[int] = None, **kwargs):
        super().__init__(weights, **kwargs)
        self.candidates = _check_int_at_least(
            self.default_candidates if candidates is None else candidates, "candidates", 2)

    def _reset(self) -> None:
        import cma  # lazy: only this method needs it
        super()._reset()
        cma_seed = int(self.rng.integers(1, 2**31 - 1))  # cma treats seed 0 as "random"
        opts = {"bounds": [0.0, 1.0], "popsize": self.candidates, "seed": cma_seed,
                "verbose": -9, "maxiter": 10**9, "tolflatfitness": 10**6}
        self.es = cma.CMAEvolutionStrategy(self.alpha.copy(), self.delta_alpha0, opts)

    def _exhausted(self) -> bool:
        stop = {k: v for k, v in self.es.stop().items() if k not in ("maxiter",)}
        return bool(stop)

    def _delta_report(self) -> np.ndarray:
        return np.asarray(self.es.sigma * np.sqrt(self.es.dC), dtype=float).reshape(-1)

    def _iterate(self) -> _Step:
        xs = self.es.ask()
        cands = [np.clip(np.asarray(x, dtype=float), 0.0, 1.0) for x in xs]
        stable = self._evaluate(cands)
        sims = [self.similarity(c) for c in cands]
        best_alpha = self.alpha.copy()
        f = [-s if ok else 1.0 + float(np.linalg.norm(c - best_alpha))
             for c, s, ok in zip(cands, sims, stable)]
        self.es.tell(xs, f)
        better = sorted((k for k, ok in enumerate(stable) if ok and sims[k] > self.current_similarity + _EPS),
                        key=lambda k: -sims[k])
        for best in better:      # the best stable candidate that its confirmations also find stable
            if self._confirmed(cands[best]):
                self._accept(cands[best])
                return _Step(accepted=True, candidate_similarity=sims[best], candidate_stable=True)
        k = int(np.argmax(sims))
        return _Step(accepted=False, candidate_similarity=sims[k], candidate_stable=bool(stable[k]))


_CLASSES = {
    "single_component": SingleComponentOptimizer,
    "correlation": CorrelationOptimizer,
    "hill_climbing": HillClimbingOptimizer,
    "policy_gradient": PolicyGradientOptimizer,
    "cma_es": CMAESOptimizer,
}

#: The optimisers by name, in the order the paper introduces them (CMA-ES is ours).
METHODS: tuple[str, ...] = tuple(_CLASSES)


def method_defaults(method: str) -> tuple[float, Optional[int], Optional[float]]:
    """(delta_alpha, candidates D, step_size eta) of ``method`` (None = not used by it): the
    paper's parameters for SC, Cor, HC and PG, ours for CMA-ES. The one place they are decided."""
    if method not in _CLASSES:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    cls = _CLASSES[method]
    return (cls.default_delta_alpha, getattr(cls, "default_candidates", None),
            getattr(cls, "default_step_size", None))


_COMMON = {"delta_alpha", "seed", "batch_size", "convergence_threshold", "convergence_window",
           "max_failures", "decrease_factor", "min_delta_alpha", "initial_alpha", "group_names",
           "similarity_fn", "confirmations"}
_EXTRA = {
    "single_component": set(),
    "correlation": {"cor_robot", "cor_human"},
    "hill_climbing": {"candidates"},
    "policy_gradient": {"candidates", "step_size"},
    "cma_es": {"candidates"},
}


def make_optimizer(method: str, weights, **params) -> BaseOptimizer:
    """Build an optimiser by name (one of ``METHODS``).

    ``params`` are the constructor keywords (``delta_alpha``, ``seed``, ``batch_size``,
    ``candidates``, ``step_size``, ``cor_robot``/``cor_human`` for ``correlation``, ...). A
    value of None means the method's default. ``candidates`` / ``step_size`` given to a method
    that does not use them are range-checked and then ignored, so a caller can pass one goal's
    fields to every method. Unknown methods, unknown parameters and out-of-range values raise
    ``ValueError`` naming them.
    """
    if method not in _CLASSES:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    known = _COMMON | {"candidates", "step_size", "cor_robot", "cor_human"}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"unknown optimiser parameter(s) {unknown}")
    # Range checks even for parameters the method ignores: a D < 1 goal is wrong for any method.
    if params.get("candidates") is not None:
        _check_int_at_least(params["candidates"], "candidates", 1)
    if params.get("step_size") is not None:
        v = float(params["step_size"])
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"step_size must be > 0, got {params['step_size']!r}")
    if method == "correlation" and (params.get("cor_robot") is None or params.get("cor_human") is None):
        raise ValueError("method 'correlation' needs cor_robot and cor_human (G x G matrices)")
    allowed = _COMMON | _EXTRA[method]
    kwargs = {k: v for k, v in params.items() if k in allowed and v is not None}
    if method == "correlation":
        return CorrelationOptimizer(weights, kwargs.pop("cor_robot"), kwargs.pop("cor_human"), **kwargs)
    return _CLASSES[method](weights, **kwargs)
