"""Two nodes in one SingleThreadedExecutor talk over DDS: FootPressure and JointState topics,
and an ExecuteGait ActionServer/ActionClient round trip."""
import rclpy
from rclpy.action import ActionClient, ActionServer
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gait_interfaces.action import ExecuteGait
from gait_interfaces.msg import FootPressure


def test_topics_between_two_nodes(ros_context, spin):
    pub_node = rclpy.create_node("transport_pub", context=ros_context)
    sub_node = rclpy.create_node("transport_sub", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(pub_node)
    executor.add_node(sub_node)
    got_pressure, got_joints = [], []
    sub_node.create_subscription(FootPressure, "/foot_pressure", got_pressure.append, qos_profile_sensor_data)
    sub_node.create_subscription(JointState, "/joint_states", got_joints.append, qos_profile_sensor_data)
    p_pub = pub_node.create_publisher(FootPressure, "/foot_pressure", qos_profile_sensor_data)
    j_pub = pub_node.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)

    def publish():
        p_pub.publish(FootPressure(trial_id="t1", left_front=1.5, left_back=2.5, right_front=3.5, right_back=4.5))
        j_pub.publish(JointState(name=["lleg_joint_4"], position=[0.7], velocity=[0.1], effort=[0.2]))

    timer = pub_node.create_timer(0.02, publish)
    try:
        assert spin(executor, lambda: got_pressure and got_joints, 15.0), "no message crossed DDS"
    finally:
        timer.cancel()
        executor.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
    assert got_pressure[0].trial_id == "t1" and got_pressure[0].right_back == 4.5
    assert got_joints[0].name == ["lleg_joint_4"] and list(got_joints[0].position) == [0.7]


def test_execute_gait_action_round_trip(ros_context, spin):
    server_node = rclpy.create_node("transport_action_server", context=ros_context)
    client_node = rclpy.create_node("transport_action_client", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(server_node)
    executor.add_node(client_node)

    def execute(goal_handle):
        req = goal_handle.request
        for k in range(req.repetitions):
            goal_handle.publish_feedback(ExecuteGait.Feedback(repetition=k, repetitions=req.repetitions))
        goal_handle.succeed()
        n = req.repetitions
        return ExecuteGait.Result(falls=0, fell=[False] * n, runs=n,
                                  lateral_swing=[0.01 * len(req.gait.points)] * n, forward_distance=[0.2] * n)

    server = ActionServer(server_node, ExecuteGait, "/execute_gait", execute)
    client = ActionClient(client_node, ExecuteGait, "/execute_gait")
    feedback = []
    try:
        assert spin(executor, lambda: client.server_is_ready(), 15.0), "action server not discovered"
        gait = JointTrajectory(joint_names=["lleg_joint_4"],
                               points=[JointTrajectoryPoint(positions=[0.1 * i]) for i in range(4)])
        send = client.send_goal_async(ExecuteGait.Goal(trial_id="a1", gait=gait, repetitions=3),
                                      feedback_callback=lambda m: feedback.append(m.feedback.repetition))
        assert spin(executor, send.done, 10.0)
        handle = send.result()
        assert handle.accepted
        res_future = handle.get_result_async()
        assert spin(executor, res_future.done, 10.0)
        result = res_future.result().result
    finally:
        server.destroy()
        client.destroy()
        executor.shutdown()
        server_node.destroy_node()
        client_node.destroy_node()
    assert result.runs == 3 and list(result.fell) == [False, False, False]
    assert list(result.lateral_swing) == [0.04, 0.04, 0.04]
    assert feedback and set(feedback) <= {0, 1, 2}
