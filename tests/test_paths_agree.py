"""The offline evaluation (experiment, benchmarks) and the graph judge the same runs: for the
same candidate and seed, the sim worker + stability monitor over DDS give the same falls,
lateral swings and regularity as TrialRunner + the verdict functions in-process."""
import math

import numpy as np
import dataclasses

import pytest

pytestmark = pytest.mark.slow


def test_graph_and_offline_evaluations_agree(ros_context, tmp_path):
    from gait_optimizer_node.conversions import arrays_to_trajectory, problem_from_trajectories
    from gait_optimizer_node.graph import GraphExecutors, build_parser, make_nodes
    from gait_optimizer_node.local_eval import judge, make_runner
    from gait_sim_node.gait import cpg_gait

    nodes = make_nodes(build_parser().parse_args(["--workers", "1", "--bag-dir", str(tmp_path)]),
                       context=ros_context)
    optimizer = nodes[-1]
    runner = GraphExecutors(nodes).start()

    class _Handle:
        is_cancel_requested = False

    try:
        problem = problem_from_trajectories(*optimizer.wait_references(_Handle()))
        alpha = np.full(len(problem.group_names), 0.05)
        seed = 4242
        graph_eval = optimizer.evaluate_gaits(
            [arrays_to_trajectory(problem.joint_names, problem.times, problem.gait(alpha))], ["agree"], 2, [seed], _Handle())[0]
    finally:
        runner.shutdown()

    gait = cpg_gait()
    offline_eval = judge(make_runner(gait), dataclasses.replace(gait, positions=problem.gait(alpha)),
                         repetitions=2, seed=seed, threshold=0.5)
    assert len(graph_eval.lateral_swing) == len(offline_eval.lateral_swing) == 2
    assert graph_eval.falls == offline_eval.falls
    assert graph_eval.stable == offline_eval.stable
    np.testing.assert_allclose(graph_eval.lateral_swing, offline_eval.lateral_swing, rtol=1e-9)
    np.testing.assert_allclose(graph_eval.forward_distance, offline_eval.forward_distance, rtol=1e-9)
    if math.isfinite(offline_eval.min_regularity):
        assert graph_eval.min_regularity == pytest.approx(offline_eval.min_regularity, rel=1e-6)
