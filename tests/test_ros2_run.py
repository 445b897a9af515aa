"""`ros2 run` (the real one, or the project's shim where ros2cli is absent) finds the workspace's
executables through the ament index and passes arguments through; every entry point fails fast on
bad arguments (one line, exit code 2) and ends cleanly on a signal (tests/test_sigint_startup.py
has Ctrl-C at random moments of start-up)."""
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


# ---- bad arguments: one clear line on stderr, no traceback, exit code 2 (issue 11) ----------
@pytest.mark.parametrize("argv, expected", [
    (["gait_optimizer_node", "graph", "--workers", "-1"], "--workers: must be >= 1, got -1"),
    (["gait_optimizer_node", "graph", "--workers", "x"], "--workers: not an integer: 'x'"),
    (["gait_optimizer_node", "graph", "--bogus"], "unrecognized arguments: --bogus"),
    (["gait_optimizer_node", "graph", "--ros-args", "-r"], "invalid ROS arguments"),
    (["gait_sim_node", "sim", "--bogus"], "unrecognized arguments: --bogus"),
    (["gait_sim_node", "sim", "--ros-args", "-p", "seed:=abc"], "seed"),
    (["stability_monitor_node", "monitor", "--ros-args", "-p", "threshold:=abc"], "threshold"),
    (["mocap_preprocessor_node", "preprocessor", "--ros-args", "-p", "cycles:=0"], "cycles"),
    (["gait_optimizer_node", "optimizer", "--ros-args", "-p", "sim_namespaces:=5"], "sim_namespaces"),
    (["gait_optimizer_node", "optimize", "--workers", "-1"], "--workers must be >= 0"),
])
def test_bad_arguments_fail_fast_in_one_line(argv, expected):
    proc = _ros2("run", *argv, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith("[")]
    assert len(lines) == 1 and expected in lines[0], proc.stderr


@pytest.mark.parametrize("package, exe", [("gait_sim_node", "sim"), ("stability_monitor_node", "monitor"),
                                          ("mocap_preprocessor_node", "preprocessor"),
                                          ("gait_optimizer_node", "optimizer"), ("gait_optimizer_node", "graph")])
def test_node_executables_have_help(package, exe):
    proc = _ros2("run", package, exe, "--help")
    assert proc.returncode == 0 and f"usage: ros2 run {package} {exe}" in proc.stdout, proc.stderr


@pytest.mark.parametrize("sig, code, word", [("SIGTERM", 143, "terminated"), ("SIGINT", 130, "interrupted")])
def test_signal_to_a_waiting_optimize_client_exits_in_one_line(own_domain, sig, code, word):
    # no server in a domain of this test's own: the client waits for /optimize_gait until the signal
    import signal as _signal
    import time as _time
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "optimize", "--server-timeout", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _time.sleep(3.0)
        proc.send_signal(getattr(_signal, sig))
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, out + err
    assert "Traceback" not in out + err
    assert err.strip() == f"optimize: {word} while waiting for /optimize_gait", err
