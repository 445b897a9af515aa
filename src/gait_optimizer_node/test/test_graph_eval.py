"""``GraphEvaluator`` / ``experiment --graph``: the paper's experiment through the ROS graph (issue 9).

Real node processes (sim worker, preprocessor, monitor) in a ROS domain of the test's own
(``own_domain``): the graph gives the offline pool's verdicts for the same seeds, the
experiment runs end to end through it, and nothing is left running afterwards, also after a
Ctrl-C.
"""
import csv
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROS2 = shutil.which("ros2")


def _experiment_command(*args) -> list:
    """``ros2 run gait_optimizer_node experiment ...`` (the user's command), or the module where
    ros2 is not on PATH."""
    if ROS2 is not None:
        return [ROS2, "run", "gait_optimizer_node", "experiment", *args]
    return [sys.executable, "-m", "gait_optimizer_node.experiment", *args]


def _domain_processes(domain: int) -> list:
    """pids (other than this one) whose environment has ROS_DOMAIN_ID=``domain``: every process
    of the test's graph inherits it, whoever its parent is now."""
    needle = f"ROS_DOMAIN_ID={domain}".encode()
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            env = pathlib.Path(f"/proc/{entry}/environ").read_bytes().split(b"\0")
            stat = pathlib.Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        if needle in env and stat[stat.rindex(")") + 2] != "Z":
            out.append(int(entry))
    return out


def _no_domain_processes(domain: int, before=(), timeout_s: float = 5.0) -> list:
    """The domain's processes not in ``before`` still running after up to ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while (left := sorted(set(_domain_processes(domain)) - set(before))) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


@pytest.fixture
def domain_before(own_domain) -> list:
    """The processes of the test's domain before it starts any (none, unless a shell exported it)."""
    return _domain_processes(own_domain)


def test_graph_and_offline_evaluators_agree_and_the_graph_stops(own_domain, domain_before, tmp_path, proc_tree):
    from gait_optimizer_node.experiment import load_problem
    from gait_optimizer_node.graph_eval import GraphEvaluator
    from gait_optimizer_node.local_eval import LocalEvaluator
    from gait_recorder.recording import summarize

    problem, gait = load_problem([], 5, "none")
    g = len(problem.group_names)
    # the initial gait, a small blend, and the human reference as is (falls with balance none)
    alphas = [np.zeros(g), np.full(g, 0.1), np.ones(g)]
    before = set(proc_tree.children(os.getpid()))
    with GraphEvaluator(problem, gait, workers=1, repetitions=2, seed=11, bag_dir=tmp_path,
                        record="agree") as graph_ev:
        nodes = [p for p in proc_tree.children(os.getpid()) if p not in before]
        assert len(nodes) == 3, [proc_tree.cmdline(p) for p in nodes]   # sim worker, preprocessor, monitor
        on_graph = graph_ev.evaluate_full(alphas[:2]) + graph_ev.evaluate_full(alphas[2:])
        assert graph_ev.count == 3 and graph_ev.history == on_graph
        bag = graph_ev.bag_path
    assert not set(proc_tree.children(os.getpid())) - before, "node processes left after close()"
    assert not _no_domain_processes(own_domain, domain_before)
    with LocalEvaluator(problem, gait, workers=1, repetitions=2, seed=11) as local_ev:
        offline = local_ev.evaluate_full(alphas[:2]) + local_ev.evaluate_full(alphas[2:])

    assert [e.stable for e in on_graph] == [e.stable for e in offline] == [True, True, False]
    assert offline[2].falls > 0
    for a, b in zip(on_graph, offline):
        assert type(a) is type(b)
        assert a.falls == b.falls and a.reason == b.reason
        np.testing.assert_allclose(a.lateral_swing, b.lateral_swing, rtol=0, atol=1e-9, equal_nan=True)
        np.testing.assert_allclose(a.forward_distance, b.forward_distance, rtol=0, atol=1e-9)
        assert (math.isnan(a.min_regularity) and math.isnan(b.min_regularity)) \
            or a.min_regularity == pytest.approx(b.min_regularity, rel=1e-9)
    assert [e.trial_id for e in on_graph] == ["exp/11/0", "exp/11/1", "exp/11/2"]
    topics = {t.name: t.count for t in summarize(bag).topics}     # the bag was finalised: it opens
    assert topics.get("/stability_verdict", 0) >= 3, topics


def test_experiment_through_the_graph_writes_its_results(own_domain, domain_before, tmp_path):
    out = tmp_path / "exp"
    proc = subprocess.run(_experiment_command(
        "--graph", "--restarts", "1", "--methods", "single_component", "--max-evaluations", "3",
        "--repetitions", "2", "--verify-runs", "2", "--workers", "1", "--out", str(out)),
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["method"], r["restart"]) for r in rows] == [("single_component", "0")]
    assert int(rows[0]["evaluations"]) <= 3 + 1
    assert (out / "table.md").exists() and (out / "bags" / "experiment").is_dir()
    assert not _no_domain_processes(own_domain, domain_before), "node processes left after the experiment"


def test_ctrl_c_stops_the_experiment_and_its_graph(own_domain, domain_before, tmp_path):
    from gait_recorder.recording import summarize
    out = tmp_path / "exp"
    proc = subprocess.Popen(_experiment_command(
        "--graph", "--restarts", "5", "--methods", "hill_climbing", "--max-evaluations", "50",
        "--repetitions", "2", "--workers", "1", "--out", str(out)),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        bag = out / "bags" / "experiment"
        deadline = time.monotonic() + 60
        while not bag.is_dir() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert bag.is_dir(), "the experiment never started recording"
        time.sleep(1.5)                              # evaluations in progress
        os.killpg(proc.pid, signal.SIGINT)           # a terminal's Ctrl-C: the whole process group
        text, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, text[-3000:]
    assert "interrupted" in text and "Traceback" not in text, text[-3000:]
    assert not _no_domain_processes(own_domain, domain_before), "node processes left after Ctrl-C"
    topics = {t.name: t.count for t in summarize(bag).topics}
    assert topics.get("/stability_verdict", 0) > 0, topics
