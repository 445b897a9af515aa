"""The runs of one ExecuteGait goal, without the node: each run executed, its messages made.

``sim_node.SimNode`` is the wiring around this: it resolves the goal (candidate gait, runs,
stabiliser, noise, seeds) from the request and its parameters, hands over its
``streams.StreamPublisher`` and the callables that publish and send feedback, and afterwards
closes the trial and finishes the goal handle. Here, per run k: the seed, the trial runner's run
(the streams' samples captured for the run's ``RobotStateSeries``), the run's
``FootPressureSeries`` and the sim clock. Nothing in this module calls rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from . import trial as trial_mod
from .gait import Gait
from .method import CONTROL_RATE_HZ
from .sim_messages import outcome_to_series
from .streams import StreamPublisher
from .trajectories import stamp_to_s


@dataclass
class GoalRuns:
    """What the runs of one goal left behind."""
    outcomes: list = field(default_factory=list)   #: RunOutcome of every completed run, in order
    closed: bool = False       #: the last run's series (last_in_trial) has been handed to ``emit``
    error: str = ""            #: "" or "<exception type>: <message>" of a simulator error
    sim_clock: float = 0.0     #: the node's simulated time [s] after the runs


def candidate_offset(runner: trial_mod.TrialRunner, candidate: Gait) -> float:
    """s from a run's start to its first candidate sample: the runner's schedule does not
    depend on the noise, and control sample i of a run is at (i + 1) / control rate."""
    return (runner.schedule(candidate)[2].start + 1) / CONTROL_RATE_HZ


def execute_runs(runner: trial_mod.TrialRunner, candidate: Gait, trial_id: str, runs: int,
                 seed_of_run: Callable[[int], int], pub: StreamPublisher, sim_clock: float,
                 should_stop: Callable[[], bool], emit: Callable, feedback: Callable,
                 shutting_down: Callable[[], bool] = lambda: False) -> GoalRuns:
    """Execute ``candidate`` ``runs`` times (run k with noise seed ``seed_of_run(k)``).

    Args:
        runner: the worker's trial runner (its stabiliser and noise already set for the goal).
        trial_id: the goal's trial id, stamped into every series.
        pub: the worker's stream publisher, ``start_trial`` already called for this goal.
        sim_clock: the node's simulated time [s] at the start; each run's series advances it.
        should_stop: polled before each run and every 10 control samples within a run (cancel,
            shutdown): the run in progress is abandoned and no series is made for it.
        emit: ``emit(states, series)`` after each completed run: its ``RobotStateSeries`` (None
            when every stream is off) and its ``FootPressureSeries``, to publish in that order.
        feedback: ``feedback(k, outcome)`` after each completed run's ``emit``.
        shutting_down: whether an exception is a consequence of the node going away (then it is
            not reported as ``error``).
    Returns:
        The outcomes, whether the trial's last series went out, any simulator error and the
        sim clock. A simulator error ends the runs; it does not raise.
    """
    done = GoalRuns(sim_clock=sim_clock)
    offset = candidate_offset(runner, candidate)
    try:
        for k in range(runs):
            if should_stop():
                break
            seed = seed_of_run(k)
            run_start = done.sim_clock
            pub.start_run(k, run_start)
            # The runner captures the streams' samples for the run's batch (capture: no Python
            # call per sample) and calls back only while a stream has a subscriber or runs are
            # paced, on the samples a stream can publish (sample_every); the fall check stays
            # vectorised in blocks either way (the same outcome).
            outs = runner.run(candidate, repetitions=1, seed=seed,
                              on_sample=pub.on_sample if pub.wants_samples else None,
                              should_stop=should_stop, sample_every=pub.sample_every, capture=pub.batching)
            if not outs:                       # interrupted within the run: no outcome
                done.sim_clock = max(done.sim_clock, pub.run_clock())
                break
            out = outs[0]
            done.outcomes.append(out)
            series = outcome_to_series(out, trial_id, k, runs, last_in_trial=k == runs - 1,
                                       run_start=run_start, candidate_offset=offset)
            done.sim_clock = stamp_to_s(series.header.stamp)
            emit(pub.run_series(out), series)
            done.closed = series.last_in_trial
            feedback(k, out)
    except Exception as exc:  # a simulator error must not take the worker down
        if not shutting_down():   # else: publishing failed because the context went away (Ctrl-C)
            done.error = f"{type(exc).__name__}: {exc}"
    return done


def seeds_for(use_seed: bool, goal_seed: int, next_own_seed: Callable[[], int]) -> Callable[[int], int]:
    """``seed_of_run`` for :func:`execute_runs`: run k of a goal with ``use_seed`` gets
    ``goal_seed + k`` (what the offline evaluator draws, so both paths judge identical runs);
    otherwise each run takes the next seed of the worker's own sequence."""
    if use_seed:
        return lambda k: (int(goal_seed) + k) % 2 ** 32
    return lambda _k: next_own_seed()

