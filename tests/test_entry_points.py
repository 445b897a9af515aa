"""The console scripts name light entry modules, so that Ctrl-C is handled from their first
moment (issue 10).

A console script imports the module its entry point names before it calls anything. Every
executable's entry point is a function of its package's ``entry_points.py``, which imports only
the standard library and ``gait_sim_node.spin`` and calls ``spin.launch`` (node executables:
flag-only handlers, then ``run_main``'s clean shutdown) or ``spin.launch_cli`` (tools: one line,
exit code 130) with the real ``main``. Checked here from the sources (ast, no imports), and
through ``ros2 run``: Ctrl-C inside the import window ends a node with exit code 0 and a tool
with one line, never a traceback.
"""
from __future__ import annotations

import ast
import importlib.util
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROS2 = shutil.which("ros2")

#: the node executables (spin.launch) and the tools (spin.launch_cli), by package
NODES = {("gait_sim_node", "sim"), ("mocap_preprocessor_node", "preprocessor"),
         ("stability_monitor_node", "monitor"), ("gait_optimizer_node", "optimizer"), ("gait_optimizer_node", "graph")}
TOOLS = {("gait_sim_node", "render"), ("mocap_preprocessor_node", "preprocess"), ("gait_optimizer_node", "optimize"),
         ("gait_optimizer_node", "replay"), ("gait_optimizer_node", "experiment"), ("gait_optimizer_node", "margin"),
         ("gait_optimizer_node", "bag_info"), ("gait_optimizer_node", "calibrate"),
         ("gait_recorder", "replay"), ("gait_recorder", "bag_info")}
#: what an entry module may import at module level
LIGHT = {"__future__", "sys", "os", "gait_sim_node"}


def console_scripts(package: str) -> dict:
    """executable -> "module:function" from the package's setup.py (ast)."""
    tree = ast.parse((ROOT / "src" / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    return {e.value.split("=")[0].strip(): e.value.split("=", 1)[1].strip() for e in value.elts}
    return {}


def _module_path(module: str) -> pathlib.Path:
    package = module.split(".")[0]
    return ROOT / "src" / package / (module.replace(".", "/") + ".py")


def _launched(fn: ast.FunctionDef):
    """(launcher name, target string) of ``return launch("...")`` / ``launch_cli("...", ...)``."""
    for node in ast.walk(fn):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) in ("launch", "launch_cli"):
            return node.func.id, node.args[0].value
    return None, None


@pytest.mark.parametrize("package, exe", sorted(NODES | TOOLS))
def test_each_executable_enters_through_a_light_module(package, exe):
    target = console_scripts(package).get(exe)
    assert target, f"{package} has no console script {exe!r}"
    module, _, func = target.partition(":")
    assert module == f"{package}.entry_points", target
    tree = ast.parse(_module_path(module).read_text())
    for node in tree.body:                      # module level: nothing heavy
        if isinstance(node, ast.Import):
            assert all(a.name.split(".")[0] in LIGHT for a in node.names), ast.dump(node)
        elif isinstance(node, ast.ImportFrom):
            assert node.module.split(".")[0] in LIGHT, node.module
            if node.module.startswith("gait_sim_node"):
                assert node.module == "gait_sim_node.spin", node.module
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == func)
    launcher, real = _launched(fn)
    assert launcher == ("launch" if (package, exe) in NODES else "launch_cli"), (target, launcher)
    real_module, _, real_func = real.partition(":")
    real_tree = ast.parse(_module_path(real_module).read_text())
    assert any(isinstance(n, ast.FunctionDef) and n.name == real_func for n in real_tree.body), real


def test_spin_imports_nothing_heavy_at_module_level():
    tree = ast.parse((ROOT / "src/gait_sim_node/gait_sim_node/spin.py").read_text())
    names = {a.name.split(".")[0] for n in tree.body if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split(".")[0] for n in tree.body if isinstance(n, ast.ImportFrom)}
    assert names <= {"__future__", "argparse", "contextlib", "os", "signal", "sys", "threading", "time"}, names


def _stress():
    path = ROOT / "benchmarks" / "stress_sigint.py"
    spec = importlib.util.spec_from_file_location("stress_sigint", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _env():
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", "171")
    return env


ros2_only = pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH: run ./setup.sh and . ./env.sh")


def _handles_sigterm(pid: int) -> bool:
    """Has the process installed spin's handlers? Python's own start-up catches SIGINT only;
    ``spin.install_signal_handlers`` catches SIGTERM too (SigCgt in /proc/<pid>/status)."""
    try:
        status = pathlib.Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(l for l in status.splitlines() if l.startswith("SigCgt:")).split()[1], 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


@pytest.mark.slow
@ros2_only
@pytest.mark.skipif(not pathlib.Path("/proc/self/status").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("name, extra_s", [("sim", 0.0), ("sim", 0.2), ("preprocessor", 0.0), ("optimizer", 0.1)])
def test_ctrl_c_while_the_node_module_imports_is_clean_through_ros2_run(name, extra_s):
    # Ctrl-C once the light entry module has installed the handlers, while the console script
    # imports MuJoCo / SciPy / rclpy and the node module (before issue 10's entry modules: a
    # KeyboardInterrupt traceback, or a Ctrl-C lost inside a C extension's import). The
    # console script's own start (interpreter, site, importlib.metadata) comes before any of
    # our code and is not covered here.
    package, exe = _stress().EXECUTABLES[name]
    proc = subprocess.Popen([ROS2, "run", package, exe], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=_env(), start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        child = None
        while time.monotonic() < deadline:
            kids = pathlib.Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
            child = int(kids[0]) if kids else None
            if child and _handles_sigterm(child):
                break
            time.sleep(0.005)
        else:
            pytest.fail("the node never installed its signal handlers")
        time.sleep(extra_s)
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=15)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    assert proc.returncode == 0 and "Traceback" not in out, out[-3000:]


@pytest.mark.slow
@ros2_only
def _pool_workers_in_group(pgid: int) -> list:
    """pids of multiprocessing spawn workers in process group ``pgid`` (from /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            if os.getpgid(int(entry)) != pgid:
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                if b"spawn_main" in fh.read():
                    pids.append(int(entry))
        except (OSError, ProcessLookupError):
            continue
    return pids


def test_ctrl_c_in_a_tool_with_worker_processes_is_one_line(tmp_path):
    # calibrate with 2 spawn workers: the workers ignore the group's SIGINT
    # (spin.children_ignore_sigint), the tool prints one line and exits 130
    # enough gaits that the tool cannot finish first; the Ctrl-C comes once both workers run
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "calibrate", "--gaits", "200", "--workers", "2",
                             "--no-progress", "--out", str(tmp_path / "cal.png")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=_env(),
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while len(_pool_workers_in_group(proc.pid)) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, "calibrate ended before its workers started"
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert proc.returncode == 130, out
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    assert out.strip().splitlines() == ["calibrate: interrupted"], out


@ros2_only
def test_the_moved_calibrate_says_where_it_went():
    out = subprocess.run([ROS2, "run", "stability_monitor_node", "calibrate"], capture_output=True, text=True,
                         env=_env(), timeout=60)
    assert out.returncode == 2 and "ros2 run gait_optimizer_node calibrate" in out.stderr, out


def test_an_exception_caused_by_a_ctrl_c_counts_as_the_ctrl_c():
    from gait_sim_node.spin import interrupted_by
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:      # what a C extension's module init makes of it
            raise ImportError("initialization failed") from ki
    except ImportError as exc:
        assert interrupted_by(exc)
    assert not interrupted_by(ValueError("x")) and interrupted_by(KeyboardInterrupt())


def test_the_headless_entry_points_keep_a_chosen_gl_backend(monkeypatch):
    from gait_sim_node.spin import headless_mujoco
    monkeypatch.setenv("MUJOCO_GL", "egl")
    headless_mujoco()
    assert os.environ["MUJOCO_GL"] == "egl"
    monkeypatch.delenv("MUJOCO_GL")
    headless_mujoco()
    assert os.environ["MUJOCO_GL"] == "disable"


@pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH (source env.sh)")
@pytest.mark.parametrize("package,tool", [("gait_recorder", "replay"), ("gait_optimizer_node", "replay"),
                                          ("gait_recorder", "bag_info"), ("gait_optimizer_node", "bag_info")])
def test_a_tool_under_two_packages_names_the_one_it_was_started_from(package, tool):
    out = subprocess.run([ROS2, "run", package, tool, "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: ros2 run {package} {tool} ")
