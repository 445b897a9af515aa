"""`ros2 run` (the real one, or the project's shim where ros2cli is absent) finds the workspace's
executables through the ament index and passes arguments through."""
import shutil
import subprocess

import pytest

ROS2 = shutil.which("ros2")
pytestmark = pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH: run ./setup.sh and . ./env.sh")


def _ros2(*args, timeout=60):
    return subprocess.run([ROS2, *args], capture_output=True, text=True, timeout=timeout)


def test_optimize_help_prints_usage():
    proc = _ros2("run", "gait_optimizer_node", "optimize", "--help")
    assert proc.returncode == 0, proc.stderr
    assert "usage: ros2 run gait_optimizer_node optimize" in proc.stdout
    for flag in ("--method", "--delta-alpha", "--candidates", "--step-size", "--max-iterations", "--seed", "--workers"):
        assert flag in proc.stdout


def test_ros_args_are_passed_through():
    # --ros-args must reach the executable, which strips it before its own argparse.
    proc = _ros2("run", "gait_optimizer_node", "optimize", "--help", "--ros-args", "-r", "__node:=x")
    assert proc.returncode == 0, proc.stderr
    assert "--method" in proc.stdout


def test_unknown_package_and_executable_are_named():
    proc = _ros2("run", "no_such_package", "x")
    assert proc.returncode != 0 and "no_such_package" in (proc.stderr + proc.stdout)
    proc = _ros2("run", "gait_optimizer_node", "no_such_exe")
    assert proc.returncode != 0 and "no_such_exe" in (proc.stderr + proc.stdout)


def test_unimplemented_verb_is_explained():
    if "ros2_shim" not in open(ROS2, errors="ignore").read():
        pytest.skip("a real ros2cli is installed")
    proc = _ros2("launch", "x", "y")
    assert proc.returncode == 2 and "not implemented" in proc.stderr


def test_sigint_to_ros2_run_reaches_the_node_and_waits_for_it():
    # A launcher stops a node by signalling the ros2 process: the executable must get the
    # SIGINT and finish its own clean shutdown (exit code 0), not be killed.
    import signal as _signal
    import time as _time
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "optimizer"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = _time.monotonic() + 60
        lines = []
        while _time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "optimize_gait ready" in line or not line:
                break
        assert any("optimize_gait ready" in line for line in lines), "".join(lines)
        proc.send_signal(_signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
