"""Ctrl-C at any moment of start-up ends every node executable cleanly (issue 10).

Each executable is started with ``ros2 run`` as the leader of a process group (as a shell does)
and the group gets SIGINT (a terminal's Ctrl-C) after a delay between 0.2 and 4 s: one seeded
random delay in each of ``RUNS`` equal slices of that range, so every phase of start-up
(interpreter, imports, ``rclpy.init``, node construction, executors, spinning) is hit. Every
run must exit within ``TIMEOUT_S`` with exit code 0, no traceback, and no process left behind.

One case is tolerated (and reported as a warning): Ctrl-C while the console script is still
importing the executable's module, before its ``main()`` exists (the node modules take 0.2-1.6 s
to import: MuJoCo, SciPy). Python's default handler raises KeyboardInterrupt there: a traceback
(``before_main``), or, rarely, swallowed inside a C extension's import so that the signal is
lost and a second one is needed (``lost_before_main``, see benchmarks/stress_sigint.py). No
``main()`` can help; the entry points must name a light module that installs the handlers first
(``gait_sim_node.spin.launch``). The ``launch`` test below checks that path strictly, with its
delays inside the import window.

``benchmarks/stress_sigint.py`` runs the same check 50 times per executable; this is its
affordable share of the suite (about 3 min on 2 cores). DDS stays on this machine: the
session's ROS_DOMAIN_ID (conftest.py), LOCALHOST discovery.
"""
import importlib.util
import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import warnings

import pytest

ROS2 = shutil.which("ros2")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH: run ./setup.sh and . ./env.sh")]

RUNS = 8
TIMEOUT_S = 10.0
LO_S, HI_S = 0.2, 4.0


def _stress():
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "stress_sigint.py"
    spec = importlib.util.spec_from_file_location("stress_sigint", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses looks its module up
    spec.loader.exec_module(mod)
    return mod


STRESS = _stress()


def _delays(name: str) -> list:
    rng = random.Random(f"test_sigint_startup:{name}")
    width = (HI_S - LO_S) / RUNS
    return [round(LO_S + (k + rng.random()) * width, 3) for k in range(RUNS)]


def _describe(out) -> str:
    tail = "\n".join(out.output.strip().splitlines()[-30:])
    return (f"{out.name}: {out.kind} after SIGINT at {out.delay_s:.2f} s "
            f"(exit code {out.returncode}, {out.exit_s:.1f} s after the signal)\n{tail}")


def _env():
    return STRESS.ros_env(domain_id=int(os.environ["ROS_DOMAIN_ID"]))


@pytest.mark.parametrize("name", list(STRESS.EXECUTABLES))
def test_ctrl_c_at_random_moments_of_start_up_exits_cleanly(name):
    bad, early = [], []
    for delay in _delays(name):
        out = STRESS.interrupt_once(name, delay, timeout_s=TIMEOUT_S, env=_env())
        if out.kind in ("before_main", "lost_before_main"):
            early.append(f"{delay:.2f} s ({out.kind})")
        elif out.kind != "clean":
            bad.append(_describe(out))
    assert not bad, f"{len(bad)} of {RUNS} start-ups did not end cleanly:\n\n" + "\n\n".join(bad)
    if early:
        warnings.warn(f"{name}: Ctrl-C at {', '.join(early)} came while the console script was still "
                      "importing the module, before main() installed the handlers (see the module doc)")


@pytest.mark.parametrize("name", list(STRESS.EXECUTABLES))
def test_ctrl_c_during_the_imports_is_clean_through_spin_launch(name):
    # the entry point run by gait_sim_node.spin.launch: the handlers exist before the imports
    rng = random.Random(f"launch:{name}")
    bad = []
    for lo, hi in ((0.15, 0.5), (0.5, 1.0), (1.0, 1.6)):
        out = STRESS.interrupt_once(name, round(rng.uniform(lo, hi), 3), timeout_s=TIMEOUT_S, env=_env(),
                                    via_launch=True)
        if out.kind != "clean" or out.returncode != 0:
            bad.append(_describe(out))
    assert not bad, "\n\n".join(bad)


@pytest.mark.parametrize("name", ["sim", "graph"])
def test_sigterm_once_up_exits_cleanly(name):
    out = STRESS.interrupt_once(name, 5.0, timeout_s=TIMEOUT_S, env=_env(), sig=signal.SIGTERM)
    assert out.kind == "clean" and out.returncode == 0, _describe(out)


def test_sigint_to_a_node_alone_is_handled_like_a_group_ctrl_c():
    # kill -INT <pid of the node> (not of ros2 run): one delivery, no duplicate from the shim
    env = _env()
    proc = subprocess.Popen([ROS2, "run", "stability_monitor_node", "monitor"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if "stability_monitor" in line:
                break
        child = pathlib.Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        assert child, "".join(lines)
        os.kill(int(child[0]), signal.SIGINT)
        rest, _ = proc.communicate(timeout=TIMEOUT_S)
        assert proc.returncode == 0 and "Traceback" not in rest, "".join(lines) + rest
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


HOLDS_THE_LOCK = textwrap.dedent("""
    import os, signal, sys, time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from gait_sim_node import spin
    spin.install_signal_handlers(force_exit=False)
    spin.init_ros(["x"])
    context = rclpy.get_default_context()
    # issue 10: the signal lands while the main thread holds the context's lock (rclpy.ok(),
    # Executor.__init__ -> Context.on_shutdown); the old handler called rclpy.try_shutdown()
    # there and waited for that lock forever
    with context._lock:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)              # the handler runs here, inside the lock
    ex = SingleThreadedExecutor()
    assert spin.stop_requested() == signal.SIGINT and rclpy.ok()
    ex.shutdown()
    rclpy.try_shutdown()
    print("ok", flush=True)
""")


def test_a_signal_while_the_main_thread_holds_the_context_lock_does_not_deadlock():
    proc = subprocess.run([sys.executable, "-c", HOLDS_THE_LOCK], capture_output=True, text=True,
                          timeout=30, env=_env())
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stdout + proc.stderr


def test_signal_handlers_only_count_and_merge_duplicates():
    from gait_sim_node import spin
    previous = {sig: signal.getsignal(sig) for sig in spin.HANDLED}
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)   # a fresh installation
        assert spin.install_signal_handlers(force_exit=False)
        assert spin.stop_requested() == 0
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)        # the same Ctrl-C, forwarded by ros2 run
        assert spin.stop_requested() == signal.SIGINT and spin.SIGNALS.count == 1
        spin.SIGNALS.last_s -= 2 * spin.REPEAT_WINDOW_S
        os.kill(os.getpid(), signal.SIGTERM)       # a second, later signal
        assert spin.SIGNALS.count == 2 and spin.SIGNALS.last == signal.SIGTERM
        assert spin.install_signal_handlers(force_exit=False) and spin.SIGNALS.count == 2  # kept
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
