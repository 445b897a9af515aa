"""Bags: written with rosbags, readable after a clean close, after SIGINT and after SIGKILL."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from gait_interfaces.msg import FootPressure, FootPressureSeries, StabilityVerdict
from gait_optimizer_node.recording import BagRecorder, deserialize, iter_messages, summarize


def _verdict(i):
    return StabilityVerdict(trial_id=f"t{i}", repetition=i, regularity=[1.0, 2.0, 3.0, 0.1 * i],
                            min_regularity=0.1 * i, threshold=0.5, stable=i % 2 == 0, reason=f"r{i}")


def test_round_trip_and_summary(tmp_path):
    path = tmp_path / "bag"
    with BagRecorder(path) as rec:
        for i in range(10):
            rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict", serialize_message(_verdict(i)),
                      1_000_000_000 + i * 1000)
            rec.write("/foot_pressure", "gait_interfaces/msg/FootPressure",
                      serialize_message(FootPressure(trial_id="x", left_front=float(i))), 1_000_000_500 + i * 1000)
    summary = summarize(path)
    assert summary.message_count == 20
    assert {t.name: t.count for t in summary.topics} == {"/foot_pressure": 10, "/stability_verdict": 10}
    assert "Topic: /stability_verdict | Type: gait_interfaces/msg/StabilityVerdict | Count: 10" in summary.format()
    decoded = deserialize(path, "/stability_verdict")
    assert [m.trial_id for m in decoded] == [f"t{i}" for i in range(10)]
    # rclpy decodes the recorded bytes back to the same message
    raw = [d for t, _, _, d in iter_messages(path, ["/stability_verdict"])]
    assert deserialize_message(raw[3], StabilityVerdict) == _verdict(3)
    stamps = [s for _, _, s, _ in iter_messages(path)]
    assert stamps == sorted(stamps)


def test_foot_pressure_series_is_recorded_and_decodes(tmp_path):
    """The per-run series (variable-length arrays, uint8[], nested Time) round-trips through a bag:
    rosbags registers FootPressureSeries from its .msg and decodes it, rclpy gets the same message."""
    series = FootPressureSeries(trial_id="s", repetition=1, runs_in_trial=5, last_in_trial=False,
                                stamps=[1.21, 1.22, 1.23], phase=[2, 2, 2], left_front=[1.0, 2.0, 3.0],
                                left_back=[4.0, 5.0, 6.0], right_front=[0.0, 0.5, 0.0], right_back=[7.0, 8.0, 9.0],
                                fell=True, fall_time=2.5, fall_reason="torso tilt", n_cycles=0)
    series.run_start.sec = 10
    path = tmp_path / "bag"
    with BagRecorder(path) as rec:
        rec.write("/sim0/foot_pressure_series", "gait_interfaces/msg/FootPressureSeries",
                  serialize_message(series), 1_000_000_000)
    assert {t.name: t.count for t in summarize(path).topics} == {"/sim0/foot_pressure_series": 1}
    (m,) = deserialize(path, "/sim0/foot_pressure_series")
    assert m.trial_id == "s" and m.repetition == 1 and m.runs_in_trial == 5 and m.run_start.sec == 10
    assert list(m.phase) == [2, 2, 2] and list(m.right_back) == [7.0, 8.0, 9.0] and m.fall_reason == "torso tilt"
    raw = next(iter_messages(path))[3]
    assert deserialize_message(raw, FootPressureSeries) == series


WRITER = textwrap.dedent("""
    import signal, sys, time
    from rclpy.serialization import serialize_message
    from gait_interfaces.msg import StabilityVerdict
    from gait_optimizer_node.recording import BagRecorder
    # As the graph's nodes do (gait_optimizer_node.graph.init_ros): a signal ends the loop,
    # then the recording is closed in order.
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    rec = BagRecorder(sys.argv[1], flush_interval_s=0.05)
    i = 0
    while not stop:
        rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict",
                  serialize_message(StabilityVerdict(trial_id=f"t{i}")), 10**9 + i * 10**6)
        i += 1
        if i == 50:
            print("ready", flush=True)
        time.sleep(0.002)
    rec.close()
""")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_bag_survives_interrupt_and_kill(tmp_path, sig):
    path = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    os.kill(proc.pid, sig)
    proc.wait(timeout=20)
    summary = summarize(path)  # opens: metadata.yaml and storage agree
    assert summary.message_count >= 50
    trial_ids = [m.trial_id for m in deserialize(path, "/stability_verdict")]
    # metadata lists what was flushed; a kill between commit and metadata rename may leave
    # a few more committed messages in the storage, never fewer
    assert len(trial_ids) >= summary.message_count
    if sig == signal.SIGINT:  # a clean shutdown closes the bag: index and storage agree exactly
        assert proc.returncode == 0 and len(trial_ids) == summary.message_count
    assert trial_ids == [f"t{i}" for i in range(len(trial_ids))]


def test_bag_info_command_reports_unreadable_bag(tmp_path, capsys):
    from gait_optimizer_node.bag_info import main
    assert main([str(tmp_path / "missing")]) == 1
    assert "cannot read bag" in capsys.readouterr().err
