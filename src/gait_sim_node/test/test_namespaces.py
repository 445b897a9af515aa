"""gait_sim_node.namespaces: the one meaning of sim_namespaces (optimizer, monitor, recorder)."""
import pytest

from gait_sim_node.namespaces import (SERIES_TYPE, SeriesWatcher, explicit, matches, parse_namespaces,
                                      series_namespaces)


def test_namespace_patterns():
    assert parse_namespaces([]) == ("*",) and parse_namespaces(None) == ("*",)
    assert parse_namespaces([], empty=("",)) == ("",)
    assert parse_namespaces(["", "/sim0/", " /lab* "]) == ("", "/sim0", "/lab*")
    with pytest.raises(ValueError, match="duplicates"):
        parse_namespaces(["", "/"])
    with pytest.raises(ValueError, match="neither a namespace"):
        parse_namespaces(["sim0"])
    with pytest.raises(ValueError, match="not a string"):
        parse_namespaces([3])
    patterns = parse_namespaces(["/sim*", ""])
    assert matches("/sim3", patterns) and matches("", patterns) and not matches("/lab/w1", patterns)
    assert matches("/lab/w1", ("*",)) and matches("", ("*",))
    assert explicit(("*", "/sim0", "")) == ["/sim0", ""]


def test_series_namespaces_of_a_graph():
    graph = [("/foot_pressure_series", [SERIES_TYPE]), ("/sim1/foot_pressure_series", [SERIES_TYPE]),
             ("/lab/w2/foot_pressure_series", [SERIES_TYPE]),
             ("/sim9/foot_pressure_series", ["std_msgs/msg/String"]),     # same name, other type
             ("/sim1/joint_states", ["sensor_msgs/msg/JointState"]), ("/my_foot_pressure_series", [SERIES_TYPE])]
    assert series_namespaces(graph) == {"", "/sim1", "/lab/w2"}


class _FakeNode:
    """What SeriesWatcher uses of an rclpy node: a graph query and a timer."""

    def __init__(self):
        self.graph, self.timers, self.logged = [], [], []

    def get_logger(self):
        node = self

        class _Log:
            def info(self, text):
                node.logged.append(text)
        return _Log()

    def get_topic_names_and_types(self):
        return list(self.graph)

    def create_timer(self, period, callback):
        self.timers.append((period, callback))


def test_series_watcher_adds_each_namespace_once():
    node, seen = _FakeNode(), []
    watcher = SeriesWatcher(node, ("/sim0", "/lab*"), seen.append)
    assert seen == ["/sim0"] and len(node.timers) == 1          # the listed one at once
    node.graph = [("/lab2/foot_pressure_series", [SERIES_TYPE]), ("/sim0/foot_pressure_series", [SERIES_TYPE]),
                  ("/other/foot_pressure_series", [SERIES_TYPE])]
    assert watcher.poll() == ["/lab2"] and watcher.poll() == []
    node.graph.append(("/lab1/foot_pressure_series", [SERIES_TYPE]))
    node.timers[0][1]()                                         # the timer's poll
    assert seen == ["/sim0", "/lab2", "/lab1"] and watcher.namespaces == seen
    # each find at run time is logged (the listed /sim0 is not a find)
    assert len(node.logged) == 2 and "/lab2/foot_pressure_series appeared" in node.logged[0]
    # only listed namespaces: no timer, no graph queries
    node2 = _FakeNode()
    SeriesWatcher(node2, ("", "/sim1"), lambda ns: None)
    assert node2.timers == []
