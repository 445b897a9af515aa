"""``ros2 run stability_monitor_node monitor``: the stability monitor node ``stability_monitor``.

Subscribes, for every simulator worker namespace ``ns`` that the parameter ``sim_namespaces``
admits (default ``["*"]``: every namespace, found at run time, so a worker started later or on
another host is judged too; namespaces and fnmatch patterns as in :mod:`gait_sim_node.namespaces`),
to ``<ns>/foot_pressure_series``
(gait_interfaces/FootPressureSeries): one message per completed run with the run's whole
candidate-phase pressure series, its fall outcome and the trial boundaries (``runs_in_trial``,
``last_in_trial``; protocol in FootPressureSeries.msg and :mod:`stability_monitor_node.series`).
Each namespace has its own :class:`~stability_monitor_node.series.TrialBook`, so parallel
workers never mix. The per-sample ``<ns>/foot_pressure`` and ``<ns>/joint_states`` streams are
NOT read: no verdict depends on a stream sample arriving (they may be decimated or off).

Publishes ``/stability_verdict`` (gait_interfaces/StabilityVerdict): one per run
(``repetition >= 0``) when its series arrives and one per trial (``repetition == -1``) when the
trial's last message arrives; stamps are that message's header stamp (simulation time).

A malformed series (NaN / inf, arrays of different lengths, ...) is refused: the reason is
logged, the run counts as unstable (``series refused: ...``) and the monitor keeps serving.

QoS (our choice): the series subscription is RELIABLE, KEEP_LAST ``queue_depth`` (default 100
runs), volatile, matching gait_sim_node's publisher: every run's series is the only copy of its
data, and a message per run is cheap to deliver reliably. Verdicts are published reliable, keep
last 1000.

Parameters (validated; invalid values are rejected with a reason):
- ``threshold`` (double, 0.5, > 0): g; changeable at run time, applies to runs judged afterwards.
- ``cycles`` (int, 5, >= 1): Eq. 2's n for a series that carries ``n_cycles == 0``
  (gait_sim_node always sends the candidate cycles executed, which the offline path uses too).
- ``sim_namespaces`` (string[], ["*"]), ``queue_depth`` (int, 100, >= 10): read-only.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult, IntegerRange
from rclpy.node import Node

from gait_interfaces.msg import FootPressureSeries, StabilityVerdict
from gait_sim_node.namespaces import SERIES_TOPIC, SeriesWatcher, declare_sim_namespaces
from gait_sim_node.qos import EVENT_QOS, SERIES_DEPTH, series_qos  # noqa: F401  (series_qos: this module's API)
from gait_sim_node.trajectories import stamp_to_s
from stability_monitor_node.regularity import DEFAULT_CYCLES, DEFAULT_THRESHOLD
from stability_monitor_node.series import (RunSeries, TrialBook, VerdictEvent, series_from_columns,
                                           series_problem)

VERDICT_QOS = EVENT_QOS
#: Default keep-last depth of the series subscription [messages = runs].
DEFAULT_SERIES_DEPTH = SERIES_DEPTH


def series_from_msg(msg: FootPressureSeries) -> tuple[RunSeries, str | None]:
    """The message as a RunSeries, and why its arrays do not fit together (or None)."""
    return series_from_columns(
        msg.trial_id, int(msg.repetition), int(msg.runs_in_trial), bool(msg.last_in_trial),
        msg.stamps, msg.phase,
        (msg.left_front, msg.left_back, msg.right_front, msg.right_back),
        fell=bool(msg.fell), fall_time=float(msg.fall_time), fall_reason=str(msg.fall_reason),
        n_cycles=int(msg.n_cycles), stamp=stamp_to_s(msg.header.stamp))


class StabilityMonitor(Node):
    """Judges every run and trial from the foot-pressure series; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("stability_monitor", **kwargs)
        # Validation callback first, so declare_parameter already rejects bad overrides.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.declare_parameter("threshold", DEFAULT_THRESHOLD, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE,
            description="g: a run is unstable when the smallest foot-pressure regularity ratio "
                        "(Eq. 2, dimensionless) is below it; must be > 0"))
        self.declare_parameter("cycles", DEFAULT_CYCLES, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="gait cycles (double steps) of a run's candidate phase, for series that do "
                        "not carry n_cycles (gait_sim_node always does)",
            integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)]))
        patterns = declare_sim_namespaces(self, "whose foot_pressure_series to judge")   # ValueError names the entry
        self.declare_parameter("queue_depth", DEFAULT_SERIES_DEPTH, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description="keep-last depth of the reliable foot_pressure_series subscriptions (runs)",
            integer_range=[IntegerRange(from_value=10, to_value=1_000_000, step=1)]))
        threshold = float(self.get_parameter("threshold").value)
        depth = int(self.get_parameter("queue_depth").value)

        self._books: dict[str, TrialBook] = {}
        self._pub = self.create_publisher(StabilityVerdict, "/stability_verdict", VERDICT_QOS)
        self._series_qos = series_qos(depth)
        self.verdicts_published = 0
        self.series_refused = 0         # malformed series (logged; counted unstable)
        self.watcher = SeriesWatcher(self, patterns, self._judge_namespace)
        self.get_logger().info(
            f"judging {[f'{p}/{SERIES_TOPIC}' for p in patterns]} (patterns matched at run time): "
            f"g={threshold:g}, queue depth {depth}")

    def _judge_namespace(self, ns: str) -> None:
        """Subscribe to a worker's series (SeriesWatcher: once per namespace)."""
        # the parameters' current values (a set_parameters since start-up applies to new books too)
        self._books[ns] = TrialBook(n_cycles=int(self.get_parameter("cycles").value),
                                    threshold=float(self.get_parameter("threshold").value))
        self.create_subscription(FootPressureSeries, f"{ns}/{SERIES_TOPIC}",
                                 lambda m, ns=ns: self._on_series(ns, m), self._series_qos)

    # ---- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == "threshold":
                try:
                    g = float(p.value)
                except (TypeError, ValueError):
                    return SetParametersResult(successful=False, reason="threshold must be a number")
                if not (math.isfinite(g) and g > 0):
                    return SetParametersResult(successful=False,
                                               reason=f"threshold must be a finite number > 0, got {p.value}")
            elif p.name == "cycles":
                if not isinstance(p.value, int) or p.value < 1:
                    return SetParametersResult(successful=False,
                                               reason=f"cycles must be an integer >= 1, got {p.value}")
        for p in params:
            # Books exist only after construction; the initial values are read there.
            for book in getattr(self, "_books", {}).values():
                if p.name == "threshold":
                    book.threshold = float(p.value)
                elif p.name == "cycles":
                    book.n_cycles = int(p.value)
        return SetParametersResult(successful=True)

    # ---- topics -------------------------------------------------------------------------
    def _on_series(self, ns: str, msg: FootPressureSeries) -> None:
        """One run's series (or a trial close): publish the verdicts it completes."""
        topic = f"{ns}/{SERIES_TOPIC}"
        what = f"{topic}: series of {msg.trial_id!r} run {msg.repetition}"
        try:
            series, problem = series_from_msg(msg)
            problem = problem or series_problem(series)
            events = self._books[ns].feed(series, problem)
        except Exception as exc:  # never let one bad message take the monitor down
            self.series_refused += 1
            self.get_logger().error(f"{what} dropped: {exc}")
            return
        if problem:
            self.series_refused += 1
            self.get_logger().error(f"{what} refused (counted unstable): {problem}")
        for event in events:
            self._publish(event, msg.header)

    def _publish(self, event: VerdictEvent, header) -> None:
        v = event.verdict
        msg = StabilityVerdict()
        msg.header = header
        msg.trial_id = event.trial_id
        msg.repetition = int(event.repetition)
        msg.fell = bool(v.fell)
        msg.regularity = [float(x) for x in np.asarray(v.regularity, dtype=float).reshape(4)]
        msg.min_regularity = float(v.min_regularity)
        msg.threshold = float(v.threshold)
        msg.stable = bool(v.stable)
        msg.reason = str(v.reason)
        msg.runs = int(event.runs)
        msg.falls = int(event.falls)
        self._pub.publish(msg)
        self.verdicts_published += 1
        # rclpy forbids two severities from one call site: one call per severity.
        if event.repetition >= 0:
            self.get_logger().debug(f"{event.trial_id} run {event.repetition}: {v.reason}")
        elif v.stable:
            self.get_logger().info(f"{event.trial_id}: stable ({v.reason})")
        else:
            self.get_logger().warning(f"{event.trial_id}: UNSTABLE ({v.reason})")


def main(args=None) -> int:
    """``ros2 run stability_monitor_node monitor [--ros-args -p threshold:=0.5 ...]``: the stability
    monitor until Ctrl-C / SIGTERM (exit 0); bad parameters: one line, exit 2 (gait_sim_node.spin)."""
    from gait_sim_node.spin import node_parser, run_main
    prog = "ros2 run stability_monitor_node monitor"
    return run_main(prog, lambda _opts: [StabilityMonitor()], args, parser=node_parser(
        prog, "The stability monitor: one /stability_verdict per run and per trial of the sim workers."))


if __name__ == "__main__":
    sys.exit(main())
