"""Bags: MCAP by default (sqlite3 on request), written with rosbags' public Writer; readable
after a clean close and after SIGINT; after SIGKILL an MCAP bag keeps every complete chunk."""
import os
import signal
import subprocess
import sys
import textwrap

import pytest
import yaml
from rclpy.serialization import deserialize_message, serialize_message

from gait_interfaces.msg import FootPressure, FootPressureSeries, StabilityVerdict
from gait_recorder.recording import (BAG_FORMATS, BagBusyError, BagRecorder, check_bag_format, deserialize,
                                           iter_messages, needs_recovery, recover, storage_files, summarize)


def _verdict(i):
    return StabilityVerdict(trial_id=f"t{i}", repetition=i, regularity=[1.0, 2.0, 3.0, 0.1 * i],
                            min_regularity=0.1 * i, threshold=0.5, stable=i % 2 == 0, reason=f"r{i}")


def _write_sample_bag(path, storage=None):
    kwargs = {} if storage is None else {"storage": storage}
    with BagRecorder(path, **kwargs) as rec:
        for i in range(10):
            rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict", serialize_message(_verdict(i)),
                      1_000_000_000 + i * 1000)
            rec.write("/foot_pressure", "gait_interfaces/msg/FootPressure",
                      serialize_message(FootPressure(trial_id="x", left_front=float(i))), 1_000_000_500 + i * 1000)
    return path


def test_default_format_is_mcap(tmp_path):
    path = _write_sample_bag(tmp_path / "bag")
    assert [f.name for f in storage_files(path)] == ["bag.mcap"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["relative_file_paths"] == ["bag.mcap"]
    assert summarize(path).storage == "mcap"


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_round_trip_and_summary(tmp_path, storage):
    path = _write_sample_bag(tmp_path / "bag", storage)
    summary = summarize(path)
    assert summary.storage == storage and summary.message_count == 20 and summary.recovered is None
    assert {t.name: t.count for t in summary.topics} == {"/foot_pressure": 10, "/stability_verdict": 10}
    text = summary.format()
    assert "Topic: /stability_verdict | Type: gait_interfaces/msg/StabilityVerdict | Count: 10" in text
    assert f"Files:             bag.{'mcap' if storage == 'mcap' else 'db3'}" in text
    decoded = deserialize(path, "/stability_verdict")
    assert [m.trial_id for m in decoded] == [f"t{i}" for i in range(10)]
    # rclpy decodes the recorded bytes back to the same message
    raw = [d for t, _, _, d in iter_messages(path, ["/stability_verdict"])]
    assert deserialize_message(raw[3], StabilityVerdict) == _verdict(3)
    stamps = [s for _, _, s, _ in iter_messages(path)]
    assert stamps == sorted(stamps)


def test_unknown_format_is_refused(tmp_path):
    with pytest.raises(ValueError, match="mcap, sqlite3"):
        BagRecorder(tmp_path / "bag", storage="db3")
    assert check_bag_format("sqlite3") == "sqlite3"


def test_mcap_bag_opens_with_the_mcap_library(tmp_path):
    """Independently of rosbags: the ``mcap`` library's reader with the ROS 2 decoder of
    ``mcap-ros2-support`` reads the schemas rosbags embedded and decodes every verdict."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    path = _write_sample_bag(tmp_path / "bag")
    with open(path / "bag.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 20
        assert {c.topic for c in summary.channels.values()} == {"/stability_verdict", "/foot_pressure"}
        got = [(ch.topic, m.log_time, d) for _, ch, m, d in reader.iter_decoded_messages(topics=["/stability_verdict"])]
    assert [t for t, _, _ in got] == ["/stability_verdict"] * 10
    assert [d.trial_id for _, _, d in got] == [f"t{i}" for i in range(10)]
    assert [list(d.regularity) for _, _, d in got][3] == pytest.approx([1.0, 2.0, 3.0, 0.3])
    assert [s for _, s, _ in got] == [1_000_000_000 + i * 1000 for i in range(10)]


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


def test_cut_off_mcap_keeps_every_complete_chunk(tmp_path):
    """A storage file cut at any byte (as SIGKILL leaves it, without metadata.yaml) recovers to a
    bag holding a time-ordered prefix of what was written: every complete chunk."""
    src = tmp_path / "src"
    n = 6000                       # ~3.1 MiB of 540-byte verdict records: three chunks and a last one
    pad = "p" * 400
    with BagRecorder(src) as rec:
        for i in range(n):
            rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict",
                      serialize_message(StabilityVerdict(trial_id=f"t{i}", reason=pad)), 10**9 + i)
    full = (src / "src.mcap").read_bytes()
    kept = []
    for cut in (20, 2**20, 2**20 + 4096, int(2.5 * 2**20), len(full) - 40, len(full)):
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / f"cut{cut}.mcap").write_bytes(full[:cut])
        assert needs_recovery(bag)
        r = recover(bag)
        assert not needs_recovery(bag) and recover(bag) is None          # done once
        summary = summarize(bag)
        assert summary.message_count == r.messages
        ids = [m.trial_id for m in deserialize(bag, "/stability_verdict")]
        assert ids == [f"t{i}" for i in range(len(ids))]
        assert "recovered" in yaml.safe_load((bag / "metadata.yaml").read_text())[
            "rosbag2_bagfile_information"]["custom_data"]
        kept.append(r.messages)
    assert kept[0] == kept[1] == 0                  # nothing before the first chunk is complete
    assert 0 < kept[2] < kept[3] < n                # each complete chunk: ~1930 messages of 1 MiB
    assert kept[4] == kept[5] == n                  # only the summary cut off: everything


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_a_bag_being_recorded_is_left_alone(tmp_path, storage):
    """No metadata.yaml yet because the writer is alive, not killed: readers refuse, nothing is
    rewritten, and the bag opens once it is closed."""
    path = tmp_path / "live"
    rec = BagRecorder(path, storage=storage)
    try:
        rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict", serialize_message(_verdict(1)), 10**9)
        rec.drain()
        assert needs_recovery(path)
        with pytest.raises(BagBusyError, match="still being recorded"):
            summarize(path)
    finally:
        rec.close()
    assert summarize(path).message_count == 1


WRITER = textwrap.dedent("""
    import signal, sys, time
    from rclpy.serialization import serialize_message
    from gait_interfaces.msg import FootPressure, StabilityVerdict
    from gait_recorder.recording import BagRecorder
    # As the graph's nodes do (gait_optimizer_node.graph.init_ros): a signal ends the loop,
    # then the recording is closed in order.
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    rec = BagRecorder(sys.argv[1], storage=sys.argv[2])
    pressure = serialize_message(FootPressure(trial_id="x" * 1000))      # ~1 KiB, like a JointState
    i = 0
    while not stop:
        rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict",
                  serialize_message(StabilityVerdict(trial_id=f"t{i}")), 10**9 + i * 10**6)
        rec.write("/foot_pressure", "gait_interfaces/msg/FootPressure", pressure, 10**9 + i * 10**6 + 1)
        i += 1
        if i % 100 == 0:
            rec.drain()
            print(i, flush=True)        # verdicts handed to the writer so far
        time.sleep(0.0002)
    rec.close()
""")


def _run_writer(path, storage, sig, min_verdicts):
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path), storage], stdout=subprocess.PIPE, text=True)
    written = 0
    while written < min_verdicts:
        written = int(proc.stdout.readline())
    os.kill(proc.pid, sig)
    rest = proc.stdout.read().split()
    proc.wait(timeout=30)
    return proc.returncode, int(rest[-1]) if rest else written


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_bag_survives_interrupt_exactly(tmp_path, storage):
    """Ctrl-C: the recording is closed, the bag holds every message written."""
    path = tmp_path / "interrupted"
    rc, written = _run_writer(path, storage, signal.SIGINT, 300)
    assert rc == 0 and not needs_recovery(path)
    summary = summarize(path)
    verdicts = [m.trial_id for m in deserialize(path, "/stability_verdict")]
    assert len(verdicts) >= written and summary.message_count == 2 * len(verdicts)
    assert verdicts == [f"t{i}" for i in range(len(verdicts))]


def test_mcap_bag_survives_kill(tmp_path):
    """SIGKILL: the bag still opens (recovered by the reader) and holds every verdict of every
    complete 1 MiB chunk, i.e. all but at most ~1 MiB of the newest messages (here ~950 pairs)."""
    path = tmp_path / "killed"
    _, written = _run_writer(path, "mcap", signal.SIGKILL, 3000)     # ~3 MiB written
    assert needs_recovery(path)
    summary = summarize(path)
    assert summary.recovered is not None and summary.recovered.messages == summary.message_count
    verdicts = [m.trial_id for m in deserialize(path, "/stability_verdict")]
    assert verdicts == [f"t{i}" for i in range(len(verdicts))]                  # a prefix, in order
    assert written - 1000 <= len(verdicts) <= written
    with open(path / "killed.mcap", "rb") as f:                      # the recovered file is complete
        from mcap.reader import make_reader
        assert make_reader(f).get_summary().statistics.message_count == summary.message_count


def test_sqlite3_bag_after_kill_opens(tmp_path):
    """rosbags' sqlite3 writer commits in close() only: a killed sqlite3 recording opens again,
    with what was committed (nothing). MCAP is the default for this reason."""
    path = tmp_path / "killed"
    _run_writer(path, "sqlite3", signal.SIGKILL, 300)
    summary = summarize(path)
    assert summary.storage == "sqlite3" and summary.recovered is not None
    assert summary.message_count == summary.recovered.messages == 0


def test_bag_info_command(tmp_path, capsys):
    from gait_recorder.bag_info import main
    assert main([str(tmp_path / "missing")]) == 1
    assert "cannot read bag" in capsys.readouterr().err
    path = _write_sample_bag(tmp_path / "bag")
    assert main([str(path)]) == 0
    out = capsys.readouterr().out
    assert "Storage id:        mcap" in out and "Messages:          20" in out
    # a bag whose writer was killed: recovered, and the command says so
    (path / "metadata.yaml").unlink()
    assert main([str(path)]) == 0
    captured = capsys.readouterr()
    assert "Messages:          20" in captured.out and "recovered" in captured.err
