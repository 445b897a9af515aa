"""stream_batch: bulk serialization of a run's stream messages from its RobotStateSeries."""
import array

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from gait_interfaces.msg import FootPressure
from gait_recorder.stream_batch import RowSerializer, StreamExpander


def test_row_serializer_matches_rclpy_for_every_row():
    rng = np.random.default_rng(3)
    names = ["j%d" % k for k in range(7)] + ["a_longer_joint_name"]   # names of several paddings
    template = JointState(name=names)
    template.position, template.velocity, template.effort = (array.array("d", bytes(64)) for _ in range(3))
    vec = (np.dtype("<f8"), 8)
    ser = RowSerializer(template, {"header.stamp.sec": (np.dtype("<i4"), 1),
                                   "header.stamp.nanosec": (np.dtype("<u4"), 1),
                                   "position": vec, "velocity": vec, "effort": vec})
    n = 50
    cols = {"header.stamp.sec": rng.integers(0, 2 ** 31, n), "header.stamp.nanosec": rng.integers(0, 10 ** 9, n),
            "position": rng.normal(size=(n, 8)), "velocity": rng.normal(size=(n, 8)),
            "effort": rng.normal(size=(n, 8))}
    rows = ser.serialize(cols)
    assert len(rows) == n
    for k, data in enumerate(rows):
        expected = JointState(name=names, position=list(cols["position"][k]), velocity=list(cols["velocity"][k]),
                              effort=list(cols["effort"][k]))
        expected.header.stamp.sec, expected.header.stamp.nanosec = (int(cols["header.stamp.sec"][k]),
                                                                    int(cols["header.stamp.nanosec"][k]))
        assert deserialize_message(data, JointState) == expected
        assert len(data) == len(serialize_message(expected))


def test_with_template_reuses_the_offsets_for_the_same_layout():
    fields = {"left_front": (np.dtype("<f8"), 1), "repetition": (np.dtype("<u4"), 1)}
    a = RowSerializer(FootPressure(trial_id="e12"), fields)
    b = a.with_template(FootPressure(trial_id="e13"))
    (row,) = b.serialize({"left_front": [2.5], "repetition": [7]})
    assert deserialize_message(row, FootPressure) == FootPressure(trial_id="e13", left_front=2.5, repetition=7)
    with pytest.raises(ValueError, match="layout differs"):
        a.with_template(FootPressure(trial_id="e1234"))


def test_row_serializer_refuses_what_it_cannot_patch():
    with pytest.raises(ValueError, match="position: the message size depends on its value"):
        RowSerializer(JointState(), {"position": (np.dtype("<f8"), 3)})     # the template has 0 elements
    ser = RowSerializer(FootPressure(trial_id="x"), {"left_front": (np.dtype("<f8"), 1)})
    with pytest.raises(ValueError, match="no values for"):
        ser.serialize({})


def test_a_sim_run_rebuilt_from_its_series_equals_the_live_streams():
    """A real trial-runner run through the sim's StreamPublisher (with a subscriber on each
    stream): the messages rebuilt from its RobotStateSeries equal the ones published live."""
    from gait_sim_node import trial
    from gait_sim_node.sim_messages import TfTemplate
    from gait_sim_node.streams import StreamPublisher
    from gait_sim_node.urdf import RobotFrames
    tf2_msgs = pytest.importorskip("tf2_msgs.msg")

    class _Pub:
        def __init__(self, msg_type=None):
            self.got, self.msg_type = [], msg_type

        def get_subscription_count(self):
            return 1

        def publish(self, msg):     # a message, or serialized bytes (the /tf template)
            if isinstance(msg, bytes):
                self.got.append(deserialize_message(msg, self.msg_type))
            else:
                self.got.append(deserialize_message(serialize_message(msg), type(msg)))

    runner = trial.TrialRunner()

    class _Node:
        _js_pub, _fp_pub, _tf_pub = _Pub(), _Pub(), _Pub(tf2_msgs.TFMessage)
        frames = RobotFrames(runner.model, prefix="sim3/", joint_names=runner.joint_names)
        template = TfTemplate(frames.frames)

        def publish_poses(self, base, joint_q, stamp_s):      # as SimNode.publish_poses
            self._tf_pub.publish(self.template.fill(self.frames.transforms(base, joint_q), stamp_s))

    node = _Node()
    pub = StreamPublisher(node, runner.joint_names)
    pub.start_trial("trial-7", 4, 10, 0.0, 0.0, every_tf=6)
    pub.start_run(3, 123.456)
    (out,) = runner.run(runner.initial_gait.repeat(2), repetitions=1, seed=5, on_sample=pub.on_sample,
                        sample_every=pub.sample_every, capture=True)
    series = pub.run_series(out)
    expander = StreamExpander()
    js = [deserialize_message(b, JointState) for b in expander.joint_states(series)]
    fp = [deserialize_message(b, FootPressure) for b in expander.foot_pressure(series)]
    tf = [deserialize_message(b, tf2_msgs.TFMessage) for b in expander.tf(series)]
    assert len(js) == len(node._js_pub.got) > 10 and len(fp) == len(node._fp_pub.got) > 10
    assert len(tf) == len(node._tf_pub.got) > 10
    assert js == node._js_pub.got
    assert fp == node._fp_pub.got
    assert tf == node._tf_pub.got
    assert tf[0].transforms[0].child_frame_id == "sim3/chest"
