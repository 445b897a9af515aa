"""``ros2 run gait_optimizer_node replay BAG``: republish a recorded bag onto the graph.

Messages go out with their original timing (scaled by ``--rate``: 2 = twice as fast,
0 = as fast as possible), serialized bytes as recorded, so a user can subscribe to old
``/stability_verdict``s, pressures or progress. Latched topics (``/robot_gait``,
``/human_reference``) are republished transient-local, everything else reliable with a
deep queue (compatible with sensor-data subscribers too). Reads MCAP and sqlite3 bags, one
message at a time; a bag whose recording was killed is recovered first (``recording.recover``).
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import Callable


def message_class(msgtype: str):
    """``'sensor_msgs/msg/JointState'`` -> the rclpy message class."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def replay_bag(node, path, rate: float = 1.0, topics: list[str] | None = None,
               should_stop: Callable[[], bool] = lambda: False, wait_for_subscribers_s: float = 0.0) -> int:
    """Publish every message of the bag at ``path`` through ``node``; returns the count published.

    ``rate`` scales time (1 = original timing, 0 = no waiting). Publishing needs no spinning,
    so this may run in any thread.
    """
    from gait_sim_node.qos import EVENT_QOS, LATCHED_QOS
    from gait_recorder.recording import LATCHED_TOPIC_SUFFIXES, iter_messages, summarize

    if rate < 0:
        raise ValueError(f"rate must be >= 0, got {rate}")
    publishers = {}
    for t in summarize(path).topics:    # publishers first, then the messages one by one
        if t.count and (topics is None or t.name in topics) and t.name not in publishers:
            qos = LATCHED_QOS if t.name.endswith(LATCHED_TOPIC_SUFFIXES) else EVENT_QOS
            publishers[t.name] = node.create_publisher(message_class(t.msgtype), t.name, qos)
    deadline = time.monotonic() + wait_for_subscribers_s
    while wait_for_subscribers_s and time.monotonic() < deadline and not should_stop():
        if all(p.get_subscription_count() > 0 for p in publishers.values()):
            break
        time.sleep(0.05)
    t0_wall, t0_bag, sent = time.monotonic(), None, 0
    for topic, _, stamp, data in iter_messages(path, topics):
        if should_stop():
            break
        if t0_bag is None:
            t0_bag = stamp
        if rate > 0:
            delay = (stamp - t0_bag) / 1e9 / rate - (time.monotonic() - t0_wall)
            if delay > 0:
                time.sleep(delay)
        publishers[topic].publish(data)
        sent += 1
    return sent


def main(argv=None) -> int:
    import rclpy
    from rclpy.utilities import remove_ros_args

    from gait_sim_node.spin import ros2_run_prog
    parser = argparse.ArgumentParser(prog=ros2_run_prog("replay", "gait_optimizer_node"),
                                     description="Republish a recorded bag onto the ROS graph.")
    parser.add_argument("bag", help="bag folder, e.g. bags/<run-name>")
    parser.add_argument("--rate", type=float, default=1.0, help="time scale: 1 original, 2 twice as fast, 0 as fast as possible")
    parser.add_argument("--topics", nargs="*", default=None, help="only these topics (default: all)")
    parser.add_argument("--wait", type=float, default=2.0, help="seconds to wait for subscribers before starting")
    args = parser.parse_args(remove_ros_args(sys.argv if argv is None else ["replay", *argv])[1:])
    from gait_recorder.recording import summarize
    try:
        summary = summarize(args.bag)
    except Exception as exc:
        print(f"replay: cannot read bag '{args.bag}': {exc}", file=sys.stderr)
        return 1
    if summary.recovered is not None:
        print(f"replay: {summary.recovered.format()}", file=sys.stderr)
    rclpy.init()
    node = rclpy.create_node("bag_replay")
    try:
        print(f"replaying {summary.message_count} messages of {args.bag} ({summary.duration_s:.1f} s) at rate {args.rate}")
        sent = replay_bag(node, args.bag, args.rate, args.topics, wait_for_subscribers_s=args.wait)
        print(f"published {sent} messages")
    except KeyboardInterrupt:
        print("replay interrupted")
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
