"""`ros2 run gait_optimizer_node graph --processes`: a process per node (issue 9).

The launcher is started with ``ros2 run`` (as a shell does, leader of a process group of its
own) in the test session's ROS domain (conftest.py). One small OptimizeGait goal through it must
succeed and leave a bag that opens; a SIGINT to the launcher alone must stop every node process
within 15 s, exit code 0. Also: one process per node, with the table's parameters, and the launch
file for full ROS 2 installs compiles (and loads, where ``launch`` is importable; here with
stand-ins for launch / launch_ros that record what it would start).
"""
import os
import pathlib
import py_compile
import shutil
import signal
import subprocess
import sys
import threading
import time
import types

import pytest

ROS2 = shutil.which("ros2")
ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "src" / "gait_optimizer_node" / "launch" / "graph.launch.py"


def _alive(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return state[state.rindex(")") + 2] != "Z"


@pytest.mark.slow
@pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH: run ./setup.sh and . ./env.sh")
def test_graph_as_processes_serves_a_goal_records_and_stops_cleanly(own_domain, ros_context, tmp_path, proc_tree,
                                                                   wait_future):
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    from gait_interfaces.action import OptimizeGait
    from gait_recorder.recording import summarize

    log = open(tmp_path / "graph.log", "w+")
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "graph", "--processes", "--workers", "2", "--seed", "3",
                             "--bag-dir", str(tmp_path / "bags"), "--bag-format", "sqlite3"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    node = rclpy.create_node("graph_processes_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    nodes = []
    try:
        # ros2 run -> the launcher -> one process per node
        deadline = time.monotonic() + 30
        launcher = None
        while time.monotonic() < deadline and launcher is None:
            launcher = next((p for p in proc_tree.children(proc.pid) if "graph" in proc_tree.cmdline(p)), None)
            time.sleep(0.1)
        assert launcher is not None, "no launcher process under ros2 run"
        while time.monotonic() < deadline and len(nodes) < 5:
            nodes = proc_tree.children(launcher)
            time.sleep(0.2)
        cmdlines = [proc_tree.cmdline(p) for p in nodes]
        # 2 sim workers, preprocessor, monitor, optimizer (+ its recorder): one process each
        assert len(nodes) == 5, cmdlines
        from gait_optimizer_node.graph import entry_point      # each child runs its executable's entry point
        for target in (entry_point("gait_sim_node", "sim"), entry_point("mocap_preprocessor_node", "preprocessor"),
                       entry_point("stability_monitor_node", "monitor"), entry_point("gait_optimizer_node", "optimizer")):
            assert any(target in c for c in cmdlines), (target, cmdlines)
        assert sum("__ns:=/sim0" in c for c in cmdlines) == 1 and sum("__ns:=/sim1" in c for c in cmdlines) == 1
        assert any("seed:=1003" in c for c in cmdlines), cmdlines
        for pid in nodes:                              # each the leader of a process group of its own
            assert os.getpgid(pid) == pid

        client = ActionClient(node, OptimizeGait, "/optimize_gait")
        assert client.wait_for_server(timeout_sec=40.0), "no /optimize_gait server"
        goal = OptimizeGait.Goal(method="hill_climbing", max_iterations=1, candidates=2, repetitions=1,
                                 confirmations=-1, seed=1, run_name="processes_test")
        handle = wait_future(client.send_goal_async(goal), 90)
        assert handle.accepted
        wrapped = wait_future(handle.get_result_async(), 120)
        assert wrapped.status == 4, wrapped.result.message        # SUCCEEDED
        assert wrapped.result.bag_path
        summary = summarize(wrapped.result.bag_path)
        topics = {t.name: t.count for t in summary.topics}
        assert topics.get("/stability_verdict", 0) > 0, topics
        assert list(pathlib.Path(wrapped.result.bag_path).glob("*.db3")), "--bag-format sqlite3 not applied"

        # SIGINT to the launcher alone (not its group): every node process ends, cleanly
        t0 = time.monotonic()
        os.kill(launcher, signal.SIGINT)
        assert proc.wait(timeout=20) == 0, pathlib.Path(log.name).read_text()[-3000:]
        while any(_alive(p) for p in nodes) and time.monotonic() - t0 < 15:
            time.sleep(0.1)
        assert not any(_alive(p) for p in nodes), "node processes left behind"
        assert time.monotonic() - t0 < 15
        text = pathlib.Path(log.name).read_text()
        assert "Traceback" not in text and "exited unexpectedly" not in text, text[-3000:]
    finally:
        executor.shutdown()
        node.destroy_node()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        for pid in nodes:
            if _alive(pid):
                os.killpg(pid, signal.SIGKILL)
        log.close()


@pytest.mark.slow
@pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH: run ./setup.sh and . ./env.sh")
def test_the_graph_stops_when_the_optimizer_dies(tmp_path, proc_tree):
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "graph", "--processes", "--workers", "1",
                             "--bag-dir", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        optimizer = None
        from gait_optimizer_node.graph import entry_point
        target = entry_point("gait_optimizer_node", "optimizer")
        while time.monotonic() < deadline and optimizer is None:
            for launcher in proc_tree.children(proc.pid):
                optimizer = next((p for p in proc_tree.children(launcher) if target in proc_tree.cmdline(p)), None)
            time.sleep(0.1)
        assert optimizer is not None
        time.sleep(1.0)
        os.kill(optimizer, signal.SIGKILL)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 1, out
        assert "/gait_optimizer" in out and "exited unexpectedly with code -9" in out, out
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_both_layouts_use_one_table(tmp_path):
    from gait_optimizer_node.graph import build_parser, node_specs, process_commands, yaml_value
    args = build_parser().parse_args(["--workers", "2", "--seed", "5", "--bag-dir", str(tmp_path),
                                      "--bag-format", "sqlite3"])
    specs = node_specs(args)
    assert [s.label for s in specs] == ["/sim0/gait_sim", "/sim1/gait_sim", "/mocap_preprocessor",
                                        "/stability_monitor", "/run_recorder", "/gait_optimizer"]
    commands = process_commands(args, ["--ros-args", "-p", "x:=1"])
    assert [s.label for s, _ in commands] == ["/sim0/gait_sim", "/sim1/gait_sim", "/mocap_preprocessor",
                                              "/stability_monitor", "/gait_optimizer"]
    optimizer_argv = commands[-1][1]
    # the recorder (in the optimizer's process) gets its parameters there; the launcher's own
    # ROS arguments come first, so the table's values win as they do in one process
    assert 'bag_format:="sqlite3"' in optimizer_argv and f"bag_dir:={yaml_value(str(tmp_path))}" in optimizer_argv
    assert optimizer_argv.index("x:=1") < optimizer_argv.index('bag_format:="sqlite3"')
    assert yaml_value("1") == '"1"' and yaml_value(1.0) == "1.0" and yaml_value(3) == "3"
    assert yaml_value([""]) == '[""]' and yaml_value(float("inf")) == ".inf"
    assert build_parser().parse_args(["--processes"]).single_process is False
    assert build_parser().parse_args(["--single-process"]).single_process is True


def _stub_launch_modules(recorded: list) -> dict:
    """Minimal stand-ins for launch / launch_ros: enough for the launch file to build its actions."""
    class Action:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class Node(Action):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            recorded.append(kwargs)

    class LaunchConfiguration(Action):
        pass

    class Context:
        def __init__(self, values):
            self.launch_configurations = values

    launch = types.ModuleType("launch")
    launch.LaunchDescription = lambda actions=(): list(actions)
    launch.actions = types.ModuleType("launch.actions")
    launch.actions.DeclareLaunchArgument = Action
    launch.actions.OpaqueFunction = Action
    launch.substitutions = types.ModuleType("launch.substitutions")
    launch.substitutions.LaunchConfiguration = LaunchConfiguration
    launch_ros = types.ModuleType("launch_ros")
    launch_ros.actions = types.ModuleType("launch_ros.actions")
    launch_ros.actions.Node = Node
    return {"launch": launch, "launch.actions": launch.actions, "launch.substitutions": launch.substitutions,
            "launch_ros": launch_ros, "launch_ros.actions": launch_ros.actions, "_context": Context}


def _load_launch_file():
    import importlib.util
    spec = importlib.util.spec_from_file_location("graph_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_launch_file_compiles_and_starts_the_same_nodes(tmp_path, monkeypatch):
    py_compile.compile(str(LAUNCH_FILE), cfile=str(tmp_path / "graph.launch.pyc"), doraise=True)
    try:   # a full ROS 2 install: load it with the real package (a bare `launch/` folder on
        import launch   # sys.path, e.g. colcon's symlinked build dir, is a namespace package: not it)
        real = hasattr(launch, "LaunchDescription")
    except ImportError:
        real = False
    recorded = []
    if not real:
        stubs = _stub_launch_modules(recorded)
        context_class = stubs.pop("_context")
        for name, module in stubs.items():
            monkeypatch.setitem(sys.modules, name, module)
    module = _load_launch_file()
    description = module.generate_launch_description()
    if real:
        assert description is not None
        return
    declared = {a.args[0]: a.kwargs.get("default_value") for a in description if a.args and isinstance(a.args[0], str)}
    assert declared["workers"] == "2" and "seed" in declared and "bag_format" in declared
    opaque = [a for a in description if "function" in a.kwargs]
    assert len(opaque) == 1
    values = dict(declared)
    values.update(seed="4", bag_dir=str(tmp_path))
    opaque[0].kwargs["function"](context_class(values))
    from gait_optimizer_node.graph import build_parser, node_specs
    specs = [s for s in node_specs(build_parser().parse_args(["--seed", "4", "--bag-dir", str(tmp_path)]))
             if s.executable]
    assert [(n["package"], n["executable"], n.get("namespace", "")) for n in recorded] == \
        [(s.package, s.executable, s.namespace) for s in specs]
    for node, spec in zip(recorded, specs):
        params = {}
        for p in node["parameters"]:
            params.update(p)
        assert {k: v for k, v in params.items() if k in spec.params} == spec.params
