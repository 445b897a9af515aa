"""Simulator worker namespaces: the one meaning of every node's ``sim_namespaces`` parameter.

A sim worker lives in a namespace (``/sim0``; ``""`` = the root) and publishes
``<ns>/foot_pressure_series``, ``<ns>/joint_states``, ... and serves ``<ns>/execute_gait``.
The optimizer (which workers to use), the stability monitor (which series to judge) and the run
recorder (which topics to record) all take the same ``sim_namespaces`` list: each entry is a
namespace or an ``fnmatch`` pattern (``*``, ``/sim*``, ``/lab?``) that is matched at run time
against the namespaces present in the ROS graph, so a worker started later, on this host or
another, is found (:class:`SeriesWatcher`). Names are plain functions of strings; the graph
query needs an rclpy node but this module imports no rclpy.
"""
from __future__ import annotations

import fnmatch
from typing import Callable

#: The one series topic every worker publishes (relative: ``<ns>/`` + this).
SERIES_TOPIC = "foot_pressure_series"
SERIES_TYPE = "gait_interfaces/msg/FootPressureSeries"
#: Every worker's per-run batch of its stream samples (gait_interfaces/RobotStateSeries).
STATE_SERIES_TOPIC = "robot_state_series"
#: s (wall) between two graph queries of a :class:`SeriesWatcher`.
WATCH_PERIOD_S = 0.5


#: ``sim_namespaces``' default in every node (optimizer, monitor, recorder): every namespace,
#: matched at run time; also what an empty list means.
DEFAULT_SIM_NAMESPACES: tuple[str, ...] = ("*",)


def declare_sim_namespaces(node, what: str, read_only: bool = True) -> tuple:
    """Declare ``node``'s ``sim_namespaces`` parameter (string[], default
    ``DEFAULT_SIM_NAMESPACES``; ``what``: which workers, for its description) and return its
    entries parsed (:func:`parse_namespaces`; ValueError names a bad entry)."""
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType
    node.declare_parameter("sim_namespaces", list(DEFAULT_SIM_NAMESPACES), ParameterDescriptor(
        type=ParameterType.PARAMETER_STRING_ARRAY, read_only=read_only,
        description=f"simulator workers {what}: namespaces ('' = root, '/sim0') or fnmatch patterns "
                    "('*', '/sim*') matched at run time; [] = ['*'] (every namespace)"))
    return parse_namespaces(node.get_parameter("sim_namespaces").value)


def parse_namespaces(values, empty=DEFAULT_SIM_NAMESPACES) -> tuple:
    """The ``sim_namespaces`` entries, normalised (whitespace and trailing ``/`` stripped,
    ``"/"`` = ``""``, the root). An empty list means ``empty`` (default ``("*",)``: every
    namespace). ValueError for duplicates or an entry that is neither a namespace (``""`` or
    ``/...``) nor a pattern."""
    out = []
    for v in list(values or []):
        if not isinstance(v, str):
            raise ValueError(f"sim_namespaces: not a string: {v!r}")
        v = v.strip()
        v = v.rstrip("/") if v not in ("", "*") else v
        if v and not (v.startswith("/") or is_pattern(v)):
            raise ValueError(f"sim_namespaces: {v!r} is neither a namespace ('', '/sim0') nor a pattern ('*', '/sim*')")
        out.append(v)
    if len(set(out)) != len(out):
        raise ValueError(f"sim_namespaces has duplicates: {list(values)}")
    return tuple(out) or tuple(empty)


def is_pattern(text: str) -> bool:
    """True if ``text`` has an fnmatch wildcard (``*``, ``?``, ``[``)."""
    return any(c in text for c in "*?[")


def matches(namespace: str, patterns) -> bool:
    """True if ``namespace`` (``""`` = root) is one of ``patterns`` or matches one."""
    return any(namespace == p or (is_pattern(p) and fnmatch.fnmatchcase(namespace, p)) for p in patterns)


def explicit(patterns) -> list:
    """The entries of ``patterns`` that name one namespace (no wildcard)."""
    return [p for p in patterns if not is_pattern(p)]


def label(namespace: str) -> str:
    """``namespace`` for a log line (the root as ``/``)."""
    return namespace or "/"


def series_namespaces(topic_names_and_types) -> set:
    """The namespaces ``ns`` whose ``<ns>/foot_pressure_series`` of type FootPressureSeries is in
    ``topic_names_and_types`` (what ``rclpy.node.Node.get_topic_names_and_types()`` returns)."""
    suffix = "/" + SERIES_TOPIC
    return {name[:-len(suffix)] for name, types in topic_names_and_types
            if name.endswith(suffix) and SERIES_TYPE in types}


class SeriesWatcher:
    """Calls ``on_namespace(ns)`` once for every worker namespace ``patterns`` admits: the
    explicit entries at once, pattern matches when a ``<ns>/foot_pressure_series`` topic appears
    in ``node``'s graph (a timer, every ``period_s``; each such find is logged on ``node``'s
    logger). Used by the nodes that subscribe per worker (monitor, recorder); a namespace is
    never dropped (a restarted worker reuses it).
    """

    def __init__(self, node, patterns, on_namespace: Callable[[str], None], period_s: float = WATCH_PERIOD_S):
        self.patterns = tuple(patterns)
        self.namespaces: list = []
        self._node = node
        self._on_namespace = on_namespace
        for ns in explicit(self.patterns):
            self._add(ns)
        self._timer = (node.create_timer(period_s, self.poll)
                       if any(is_pattern(p) for p in self.patterns) else None)

    def poll(self) -> list:
        """Look at the graph now; returns the namespaces added by this call."""
        new = sorted(ns for ns in series_namespaces(self._node.get_topic_names_and_types())
                     if ns not in self.namespaces and matches(ns, self.patterns))
        for ns in new:
            self._node.get_logger().info(f"sim worker {label(ns)}: {ns}/{SERIES_TOPIC} appeared "
                                         f"(matches {list(self.patterns)})")
            self._add(ns)
        return new

    def _add(self, ns: str) -> None:
        self.namespaces.append(ns)
        self._on_namespace(ns)
