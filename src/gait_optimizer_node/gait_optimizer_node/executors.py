"""How the graph's nodes are spun in one process: an executor per node, each in its own thread.

Used by ``graph --single-process`` (every node) and by ``ros2 run gait_optimizer_node optimizer``
(the optimizer and its run recorder). It lives here, below both, so that the optimizer's ``main``
does not import the launcher that imports the optimizer (issue 10: no import cycle).
"""
from __future__ import annotations

from gait_sim_node import spin

class GraphExecutors(spin.NodeThreads):
    """Spin each node of the graph with an executor of its own, each in its own thread
    (``gait_sim_node.spin.NodeThreads``), and close an open recording before the executors stop.

    Why an executor per node: each SingleThreadedExecutor rebuilds its wait set from its own
    nodes' entities on every wake, so one node's traffic (the recorder drains /foot_pressure and
    /joint_states from a timer; the monitor takes one message per run) does not make the
    others' waits longer. The action servers' execute callbacks run their work off the executor
    (``gait_sim_node.spin.run_in_thread``, which also says why no MultiThreadedExecutor).
    """

    def shutdown(self, timeout_s: float = 5.0) -> None:
        for node in self.nodes:
            stop = getattr(node, "stop", None) if node.get_name() == "run_recorder" else None
            if stop is not None:
                stop()
        super().shutdown(timeout_s)
