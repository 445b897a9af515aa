"""goal_runs.execute_runs without a node: the runs of one goal, their series and seeds, a stop
and a simulator error (the sim node's tests cover the same through ExecuteGait)."""
from __future__ import annotations

import numpy as np
import pytest

from gait_sim_node import trial as trial_mod
from gait_sim_node.gait import cpg_gait
from gait_sim_node.goal_runs import candidate_offset, execute_runs, seeds_for
from gait_sim_node.sim_params import stream_every
from gait_sim_node.streams import StreamPublisher


class _Publisher:
    """A publisher nobody subscribes to (the StreamPublisher only asks for the count)."""

    def get_subscription_count(self) -> int:
        return 0


class _NodeWithoutViewers:
    """What StreamPublisher reads of the sim node when no viewer listens: three publishers."""
    _js_pub = _fp_pub = _tf_pub = _Publisher()
    frames = None


@pytest.fixture(scope="module")
def runner():
    gait = cpg_gait()
    return trial_mod.TrialRunner(initial_gait=gait, noise=trial_mod.scaled_noise(1.0),
                                 timing=trial_mod.TrialTiming.for_gait(gait))


def _publisher(runner, streams: bool) -> StreamPublisher:
    pub = StreamPublisher(_NodeWithoutViewers(), runner.joint_names)
    every = stream_every(25.0) if streams else 0
    pub.start_trial("t1", every, every, 0.0, 0.0)
    return pub


def test_each_run_is_the_runners_own_with_its_series_in_order(runner):
    gait = cpg_gait()
    emitted, fed = [], []
    done = execute_runs(runner, gait, "t1", 2, seeds_for(True, 40, lambda: 0), _publisher(runner, True), 3.0,
                        should_stop=lambda: False, emit=lambda states, series: emitted.append((states, series)),
                        feedback=lambda k, out: fed.append(k))
    assert not done.error and done.closed and fed == [0, 1] and len(done.outcomes) == 2
    alone = [runner.run(gait, repetitions=1, seed=40 + k)[0] for k in range(2)]
    for got, want in zip(done.outcomes, alone):       # seed + k, as the offline evaluator draws
        np.testing.assert_array_equal(got.pressures, want.pressures)
    series = [s for _, s in emitted]
    assert [s.repetition for s in series] == [0, 1] and [s.last_in_trial for s in series] == [False, True]
    assert all(s.trial_id == "t1" and s.runs_in_trial == 2 for s in series)
    # the clock starts at the given sim time and ends at the last series' stamp
    assert series[0].run_start.sec == 3 and done.sim_clock > 3.0 + 2 * len(alone[0].torso_times) / 100.0 - 1e-6
    assert all(states is not None and states.trial_id == "t1" for states, _ in emitted)
    assert candidate_offset(runner, gait) > 0.0


def test_without_streams_no_state_series_and_the_own_seed_sequence(runner):
    drawn = iter([7, 8, 9])
    emitted = []
    done = execute_runs(runner, cpg_gait(), "t1", 2, seeds_for(False, 0, lambda: next(drawn)),
                        _publisher(runner, False), 0.0, should_stop=lambda: False,
                        emit=lambda states, series: emitted.append(states), feedback=lambda k, out: None)
    assert [o.seed for o in done.outcomes] == [7, 8] and emitted == [None, None]


def test_a_stop_before_the_second_run_leaves_the_trial_open(runner):
    calls = []
    done = execute_runs(runner, cpg_gait(), "t1", 3, seeds_for(True, 0, lambda: 0), _publisher(runner, True), 0.0,
                        should_stop=lambda: len(calls) >= 1, emit=lambda states, series: calls.append(series),
                        feedback=lambda k, out: None)
    assert len(done.outcomes) == 1 and not done.closed and not done.error


def test_a_simulator_error_ends_the_runs_without_raising(runner):
    def emit(states, series):
        raise RuntimeError("publisher gone")
    done = execute_runs(runner, cpg_gait(), "t1", 2, seeds_for(True, 0, lambda: 0), _publisher(runner, False), 0.0,
                        should_stop=lambda: False, emit=emit, feedback=lambda k, out: None)
    assert done.error == "RuntimeError: publisher gone" and len(done.outcomes) == 1 and not done.closed
    quiet = execute_runs(runner, cpg_gait(), "t1", 2, seeds_for(True, 0, lambda: 0), _publisher(runner, False), 0.0,
                         should_stop=lambda: False, emit=emit, feedback=lambda k, out: None,
                         shutting_down=lambda: True)
    assert quiet.error == ""          # the context went away (Ctrl-C): not a simulator error
