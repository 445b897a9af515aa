"""OptimizeGait goal validation: bad goals are refused with the field named; defaults are the paper's."""
import pytest

from gait_interfaces.action import OptimizeGait
from gait_optimizer_node.goals import GoalError, resolve_goal


def goal(**kw):
    kw.setdefault("method", "hill_climbing")
    return OptimizeGait.Goal(**kw)


def test_paper_defaults_fill_zero_fields():
    hc = resolve_goal(goal())
    assert (hc.delta_alpha, hc.candidates, hc.repetitions) == (0.1, 10, 5)
    pg = resolve_goal(goal(method="policy_gradient"))
    assert (pg.delta_alpha, pg.candidates, pg.step_size) == (0.1, 25, 0.2)
    assert resolve_goal(goal(method="single_component")).delta_alpha == 0.05
    assert resolve_goal(goal(method="correlation")).delta_alpha == 0.1


def test_explicit_values_are_kept():
    g = resolve_goal(goal(delta_alpha=0.3, candidates=4, max_iterations=7, seed=9, repetitions=2, run_name="r1"))
    assert (g.delta_alpha, g.candidates, g.max_iterations, g.seed, g.repetitions, g.run_name) == (0.3, 4, 7, 9, 2, "r1")


@pytest.mark.parametrize("fields, word", [
    ({"method": "simulated_annealing"}, "unknown method"),
    ({"delta_alpha": 1.5}, "delta_alpha"),
    ({"delta_alpha": -0.1}, "delta_alpha"),
    ({"delta_alpha": float("nan")}, "delta_alpha"),
    ({"method": "policy_gradient", "step_size": 2.0}, "step_size"),
    ({"method": "policy_gradient", "step_size": -1.0}, "step_size"),
    ({"method": "cma_es", "candidates": 1}, "candidates"),
    ({"repetitions": 1000}, "repetitions"),
    ({"run_name": "../escape"}, "run_name"),
    ({"convergence_threshold": -1.0}, "convergence_threshold"),
    ({"balance": "zmp"}, "unknown balance"),
    ({"confirmations": -2}, "confirmations"),
    ({"confirmations": 11}, "confirmations"),
    # non-finite floats, huge budgets: refused with the field named
    ({"delta_alpha": float("inf")}, "delta_alpha must be a finite number"),
    ({"delta_alpha": float("-inf")}, "delta_alpha must be a finite number"),
    ({"method": "policy_gradient", "step_size": float("nan")}, "step_size must be a finite number"),
    ({"step_size": float("inf")}, "step_size must be a finite number"),
    ({"convergence_threshold": float("nan")}, "convergence_threshold must be a finite number"),
    ({"convergence_threshold": float("inf")}, "convergence_threshold must be a finite number"),
    ({"max_iterations": 10_001}, r"max_iterations must be in \[1, 10000\]"),
    ({"max_iterations": 2**32 - 1}, "max_iterations"),
    ({"candidates": 1001}, "candidates"),
    ({"method": "cma_es", "candidates": 2**32 - 1}, "candidates"),
    ({"repetitions": 101}, "repetitions"),
    ({"repetitions": 2**32 - 1}, "repetitions"),
])
def test_bad_goals_name_the_problem(fields, word):
    with pytest.raises(GoalError, match=word):
        resolve_goal(goal(**fields))


def test_balance_defaults_to_the_filter_and_the_paper_path_stays_selectable():
    g = resolve_goal(goal())
    assert (g.balance, g.stabilizer, g.max_iterations) == ("com", "ankle", 30)
    assert resolve_goal(goal(method="policy_gradient")).max_iterations == 40
    assert resolve_goal(goal(stabilizer="none")).stabilizer == "none"
    with pytest.raises(GoalError, match="unknown stabilizer 'hip'"):
        resolve_goal(goal(stabilizer="hip"))
    assert resolve_goal(goal(balance="none")).balance == "none"
    assert resolve_goal(goal(balance=" com ")).balance == "com"


def test_confirmations_default_to_one_and_minus_one_is_the_paper():
    assert resolve_goal(goal()).confirmations == 1
    assert resolve_goal(goal(confirmations=-1)).confirmations == 0
    assert resolve_goal(goal(confirmations=3)).confirmations == 3


def test_the_bounds_themselves_are_accepted():
    from gait_optimizer_node.goals import MAX_CANDIDATES, MAX_ITERATIONS, MAX_REPETITIONS
    g = resolve_goal(goal(max_iterations=MAX_ITERATIONS, candidates=MAX_CANDIDATES, repetitions=MAX_REPETITIONS))
    assert (g.max_iterations, g.candidates, g.repetitions) == (MAX_ITERATIONS, MAX_CANDIDATES, MAX_REPETITIONS)
    # a field the method does not use is still checked, and 0 still means the default
    assert resolve_goal(goal(step_size=0.0, convergence_threshold=0.0)).step_size == 0.0


def test_goal_defaults_are_the_optimisers_own():
    import numpy as np
    from gait_optimizer_node.optimizers import METHODS, make_optimizer
    for m in METHODS:
        g = resolve_goal(goal(method=m))
        extra = {"cor_robot": np.eye(11), "cor_human": np.eye(11)} if m == "correlation" else {}
        o = make_optimizer(m, np.ones(11), **extra)
        assert g.delta_alpha == o.delta_alpha0
        if hasattr(o, "candidates"):
            assert g.candidates == o.candidates
        if hasattr(o, "step_size"):
            assert g.step_size == o.step_size
