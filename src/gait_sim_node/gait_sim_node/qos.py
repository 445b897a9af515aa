"""The QoS profiles of the graph's topics, in one place (imports only ``rclpy.qos``).

Every package imports these instead of writing its own copy, so a publisher and its
subscribers cannot drift apart:

* ``LATCHED_QOS``: reliable, transient-local, keep last 1 -- ``/robot_gait``,
  ``/human_reference``, ``<ns>/robot_description`` (what robot_state_publisher offers): a late
  subscriber still gets the last message.
* ``EVENT_QOS``: reliable, volatile, keep last 1000 -- ``/stability_verdict``,
  ``/optimization_progress`` (one message per event; none may be lost in a burst).
* ``SERIES_QOS`` / ``series_qos(depth)``: reliable, volatile, keep last 100 (``depth``) --
  ``<ns>/foot_pressure_series`` (each run's series is the only copy of the data its verdict is
  computed from; volatile so that a late monitor is not handed runs already decided).
* ``SENSOR_QOS``: ROS 2's sensor-data profile (best effort, volatile, keep last 5) --
  ``<ns>/foot_pressure``, ``<ns>/joint_states``.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
EVENT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
#: Default keep-last depth of ``foot_pressure_series`` [messages = runs].
SERIES_DEPTH = 100


def series_qos(depth: int = SERIES_DEPTH) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth`` profile of ``foot_pressure_series``."""
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


SERIES_QOS = series_qos()
SENSOR_QOS = qos_profile_sensor_data
