"""Validation and defaults of OptimizeGait goals (shared by the server and the client).

A field left at 0 / "" takes the method's default: the paper's parameters (Wehner &
Bennewitz 2011) for the four methods of the paper, ours for CMA-ES.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from gait_optimizer_node.optimizers import METHODS, method_defaults  # noqa: F401  (METHODS re-exported)
from gait_sim_node.method import RUNS_PER_EVALUATION

DEFAULT_MAX_ITERATIONS = 40
#: The optimiser a client asks for when its user names none (OptimizeGait.method has no default).
DEFAULT_METHOD = "hill_climbing"
#: Method-specific iteration budgets where the default differs: hill climbing with the balance
#: filter reaches its plateau in ~25 iterations, and 30 keeps the main job within 10 minutes.
MAX_ITERATIONS_BY_METHOD = {"hill_climbing": 30}
#: Blend modes (``problem.BALANCE_MODES``) and the default of a goal that leaves ``balance`` empty:
#: the balance filter, our best option (measurements in the gait_optimizer_node README).
DEFAULT_BALANCE = "com"
#: Stabiliser of a goal that leaves ``stabilizer`` empty (``gait_sim_node.trial.STABILIZERS``).
DEFAULT_STABILIZER = "ankle"
DEFAULT_REPETITIONS = RUNS_PER_EVALUATION
#: Further evaluations a stable candidate must pass before it is accepted, for a goal that leaves
#: ``confirmations`` at 0 (-1 = none, the paper). One: without it, 7 of 14 accepted hill-climbing
#: gaits of a main-job run failed 20 fresh runs (gait_optimizer_node README, "Confirmed acceptance").
DEFAULT_CONFIRMATIONS = 1
MAX_CONFIRMATIONS = 10
MAX_REPETITIONS = 100
#: Upper bounds of a goal's budget: far above any real run (the main job uses 30 iterations, D 10),
#: low enough that a typo (or a uint32 wrapped from -1) is refused instead of running for weeks.
MAX_ITERATIONS = 10_000
MAX_CANDIDATES = 1000


class GoalError(ValueError):
    """An OptimizeGait goal that cannot be run; the message names the field."""


@dataclass(frozen=True)
class ResolvedGoal:
    method: str
    delta_alpha: float
    candidates: int
    step_size: float
    max_iterations: int
    seed: int
    convergence_threshold: float
    repetitions: int
    run_name: str
    balance: str = DEFAULT_BALANCE
    stabilizer: str = DEFAULT_STABILIZER
    confirmations: int = DEFAULT_CONFIRMATIONS


def _finite(goal, field: str) -> float:
    """``goal.<field>`` as a float; GoalError naming the field for NaN / inf."""
    value = float(getattr(goal, field))
    if not math.isfinite(value):
        raise GoalError(f"{field} must be a finite number, got {value}")
    return value


def resolve_goal(goal) -> ResolvedGoal:
    """Check an OptimizeGait goal (or anything with its fields) and fill in defaults."""
    for field in ("delta_alpha", "step_size", "convergence_threshold"):
        _finite(goal, field)
    method = str(goal.method).strip()
    if method not in METHODS:
        raise GoalError(f"unknown method '{goal.method}': expected one of {', '.join(METHODS)}")
    d_alpha, d_cand, d_eta = method_defaults(method)
    delta_alpha = float(goal.delta_alpha) or d_alpha
    if not (0.0 < delta_alpha <= 1.0) or delta_alpha != delta_alpha:
        raise GoalError(f"delta_alpha must be in (0, 1], got {goal.delta_alpha}")
    candidates = int(goal.candidates)
    if candidates < 0:
        raise GoalError(f"candidates (D) must be >= 1, got {candidates}")
    if candidates > MAX_CANDIDATES:
        raise GoalError(f"candidates (D) must be at most {MAX_CANDIDATES}, got {candidates}")
    candidates = candidates or (d_cand or 1)
    if d_cand is not None and candidates < 1:
        raise GoalError(f"candidates (D) must be >= 1, got {candidates}")
    if method == "cma_es" and candidates < 2:
        raise GoalError(f"candidates (CMA-ES population) must be >= 2, got {candidates}")
    step_size = float(goal.step_size)
    if step_size < 0 or step_size != step_size:
        raise GoalError(f"step_size (eta) must be > 0, got {goal.step_size}")
    step_size = step_size or (d_eta or 0.0)
    if method == "policy_gradient" and not (0 < step_size <= 1):
        raise GoalError(f"step_size (eta) must be in (0, 1], got {step_size}")
    max_iterations = int(goal.max_iterations) or MAX_ITERATIONS_BY_METHOD.get(method, DEFAULT_MAX_ITERATIONS)
    if not 1 <= max_iterations <= MAX_ITERATIONS:
        raise GoalError(f"max_iterations must be in [1, {MAX_ITERATIONS}], got {goal.max_iterations}")
    threshold = float(goal.convergence_threshold)
    if threshold < 0 or threshold != threshold:
        raise GoalError(f"convergence_threshold must be >= 0, got {goal.convergence_threshold}")
    repetitions = int(getattr(goal, "repetitions", 0)) or DEFAULT_REPETITIONS
    if not 1 <= repetitions <= MAX_REPETITIONS:
        raise GoalError(f"repetitions must be in [1, {MAX_REPETITIONS}], got {repetitions}")
    run_name = str(getattr(goal, "run_name", "")).strip()
    if run_name and (run_name.startswith(".") or "/" in run_name or "\\" in run_name):
        raise GoalError(f"run_name must be a plain folder name, got '{run_name}'")
    from gait_optimizer_node.problem import BALANCE_MODES
    balance = str(getattr(goal, "balance", "")).strip() or DEFAULT_BALANCE
    if balance not in BALANCE_MODES:
        raise GoalError(f"unknown balance '{balance}': expected one of {', '.join(BALANCE_MODES)}")
    from gait_sim_node.trial import STABILIZERS
    stabilizer = str(getattr(goal, "stabilizer", "")).strip() or DEFAULT_STABILIZER
    if stabilizer not in STABILIZERS:
        raise GoalError(f"unknown stabilizer '{stabilizer}': expected one of {', '.join(STABILIZERS)}")
    confirmations = int(getattr(goal, "confirmations", 0))
    if not -1 <= confirmations <= MAX_CONFIRMATIONS:
        raise GoalError(f"confirmations must be -1 (none), 0 (default {DEFAULT_CONFIRMATIONS}) or up to "
                        f"{MAX_CONFIRMATIONS}, got {confirmations}")
    confirmations = DEFAULT_CONFIRMATIONS if confirmations == 0 else max(0, confirmations)
    return ResolvedGoal(method, delta_alpha, candidates, step_size, max_iterations, int(goal.seed),
                        threshold, repetitions, run_name, balance, stabilizer, confirmations)
