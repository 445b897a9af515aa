"""How the graph's nodes are spun in one process: an executor per node, each in its own thread.

Used by ``graph --single-process`` (every node) and by ``ros2 run gait_optimizer_node optimizer``
(the optimizer and its run recorder). It lives here, below both, so that the optimizer's ``main``
does not import the launcher that imports the optimizer (issue 10: no import cycle).
"""
from __future__ import annotations

from gait_sim_node import spin

#: Nodes whose callbacks block (action execute callbacks run a whole trial / optimisation)
#: and must still serve cancels and results meanwhile: they get a small thread pool.
BLOCKING_NODE_NAMES = ("gait_sim", "gait_optimizer")


class GraphExecutors(spin.NodeThreads):
    """Spin each node of the graph with an executor of its own, each in its own thread
    (``gait_sim_node.spin.NodeThreads``), and close an open recording before the executors stop.

    Why not one executor for all: rclpy's MultiThreadedExecutor costs about 1-2 ms of GIL time
    per callback with many entities (the recorder drains /foot_pressure and /joint_states from a
    timer instead of one callback per sample, the monitor takes one per run, from
    /foot_pressure_series), so one shared executor slows the whole graph. A SingleThreadedExecutor per node keeps
    each wait set small; the nodes whose action callbacks block get a MultiThreadedExecutor of
    three threads.
    """

    def __init__(self, nodes):
        super().__init__(nodes, num_threads={name: 3 for name in BLOCKING_NODE_NAMES})

    def shutdown(self, timeout_s: float = 5.0) -> None:
        for node in self.nodes:
            stop = getattr(node, "stop", None) if node.get_name() == "run_recorder" else None
            if stop is not None:
                stop()
        super().shutdown(timeout_s)
