#!/usr/bin/env python3
"""Ctrl-C at random moments of start-up, for every node executable (issue 10).

    . ./env.sh && python benchmarks/stress_sigint.py [--runs 50] [--seed 0] [--exe optimizer ...]

For each executable, ``--runs`` times: start it with ``ros2 run`` as the leader of a new process
group (as a shell starts a command), wait a random delay (``--min-delay`` .. ``--max-delay`` s,
from ``random.Random(seed)``), send SIGINT to the whole group (what a terminal's Ctrl-C does)
and wait ``--timeout`` s for the group to exit. Each start-up is classed:

- ``clean``: exit code 0, no ``Traceback`` in its output, and no process of the group left
  behind (or 254 / 130 without a traceback: killed by the SIGINT before Python had started;
  ``ros2 run`` exits with 254 for a child killed by SIGINT, a shell says 130);
- ``before_main``: a KeyboardInterrupt traceback from Python's default SIGINT handler while
  the console script was still importing the executable's module: its ``main()`` had not run
  yet, so nothing in it can catch that (see ``gait_sim_node.spin.launch``);
- ``lost_before_main``: still running after ``--timeout`` s, and a second SIGINT then ended it
  with exit code 0: the first one never reached the handlers (main() would have shut down at
  once), it was lost before main() installed them: a KeyboardInterrupt from Python's default
  handler inside a C extension's import was swallowed there (seen on ~1 in 150 Ctrl-Cs of the
  optimizer's 0.2-0.55 s import window). Same cure as ``before_main``;
- ``traceback``: it exited, but printed another traceback;
- ``bad_exit``: it exited with another code;
- ``orphan``: ``ros2 run`` exited, a process of its group was still alive (killed);
- ``hang``: still running after ``--timeout`` s, and not ended cleanly by a second SIGINT either
  (exit code 130 from the handlers' forced exit, or still running: the group is killed).

``--cli`` does the same for the command-line tools (``CLI_TOOLS``: render, preprocess, calibrate,
optimize, replay, bag_info, experiment, margin, each with arguments that keep it busy for a few
seconds, outputs under a temporary folder). A tool's Ctrl-C is ``clean`` when it exits with 0 or
130 (254 / 130 before Python started), with no traceback; ``done`` when the tool had finished
before the signal (its exit code is its own).

Prints one line per executable with the counts, and the outputs of the first non-clean runs.
Exit code 0 when every run was clean. DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE
=LOCALHOST) in a ROS domain of its own (``ROS_DOMAIN_ID`` if set, else 102 + pid % 100).
The test suite runs a few delays per executable (tests/test_sigint_startup.py) with this code.
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import os
import random
import re
import shutil
import signal
import pathlib
import subprocess
import sys
import tempfile
import time

#: name -> the ``ros2 run`` arguments of every node executable (setup.py entry_points)
EXECUTABLES = {
    "sim": ("gait_sim_node", "sim"),
    "preprocessor": ("mocap_preprocessor_node", "preprocessor"),
    "monitor": ("stability_monitor_node", "monitor"),
    "optimizer": ("gait_optimizer_node", "optimizer"),
    "graph": ("gait_optimizer_node", "graph"),
}
#: name -> the ``ros2 run`` package, executable and arguments of every command-line tool; ``{tmp}``
#: is a fresh temporary folder, ``{bag}`` a bag (``--bag``, default: the newest under bags/)
CLI_TOOLS = {
    "render": ("gait_sim_node", "render", ["--out", "{tmp}/render", "--snapshots", "2"]),
    "preprocess": ("mocap_preprocessor_node", "preprocess", ["-o", "{tmp}/human.csv", "--plots", "{tmp}/plots"]),
    "calibrate": ("gait_optimizer_node", "calibrate", ["--gaits", "3", "--out", "{tmp}/cal.png"]),
    "optimize": ("gait_optimizer_node", "optimize", ["--server-timeout", "20"]),
    "replay": ("gait_optimizer_node", "replay", ["{bag}", "--wait", "0.5"]),
    "bag_info": ("gait_optimizer_node", "bag_info", ["{bag}"]),
    "experiment": ("gait_optimizer_node", "experiment", ["--restarts", "1", "--methods", "hill_climbing",
                                                         "--max-iterations", "2", "--verify-runs", "2",
                                                         "--workers", "2", "--out", "{tmp}/experiment"]),
    "margin": ("gait_optimizer_node", "margin", ["--studies", "knee", "hip_pitch", "--balance", "none", "--stabilizer", "none",
                                                 "--repetitions", "2", "--workers", "2", "--out", "{tmp}/margin"]),
}
#: name -> the entry point of each (``--launch`` runs it through gait_sim_node.spin.launch)
ENTRY_POINTS = {
    "sim": "gait_sim_node.sim_node:main",
    "preprocessor": "mocap_preprocessor_node.preprocessor_node:main",
    "monitor": "stability_monitor_node.monitor_node:main",
    "optimizer": "gait_optimizer_node.optimizer_node:main",
    "graph": "gait_optimizer_node.graph:main",
}

#: exit codes of a clean Ctrl-C: 0 (the node shut down); 254 (``ros2 run``'s code for a child
#: killed by SIGINT: sys.exit(-2)) or 130 (a shell's) when the signal came before Python started
CLEAN_CODES = (0, 130, 254)
OUTCOMES = ("clean", "before_main", "lost_before_main", "traceback", "bad_exit", "orphan", "hang")
CLI_OUTCOMES = ("clean", "done", "traceback", "bad_exit", "orphan", "hang")


def raised_before_main(output: str) -> bool:
    """Is the traceback in ``output`` a KeyboardInterrupt raised before the executable's ``main()``
    ran? Once ``main()`` has installed the handlers of gait_sim_node.spin, nothing raises
    KeyboardInterrupt, so one from Python's default handler with no frame of a ``main`` came
    while the interpreter started or the console script imported the entry point's module.
    (When the duplicate SIGINT forwarded by ``ros2 run`` lands while the first traceback is
    being printed, Python can only dump the exception object: "lost sys.stderr", no frames.)"""
    if "KeyboardInterrupt" not in output or "Traceback (most recent call last):" not in output:
        return False
    return not re.search(r", in (main|run_main|_run)\b", output)


@dataclasses.dataclass
class Outcome:
    name: str
    delay_s: float
    kind: str
    returncode: "int | None"
    exit_s: float          # from the signal to the exit of ros2 run (timeout for a hang)
    output: str


def ros_env(domain_id: "int | None" = None) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    else:
        env.setdefault("ROS_DOMAIN_ID", str(102 + os.getpid() % 100))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def interrupt_once(name: str, delay_s: float, *, timeout_s: float = 10.0, env: "dict | None" = None,
                   extra_args=(), sig: int = signal.SIGINT, via_launch: bool = False,
                   command: "list | None" = None) -> Outcome:
    """Start ``ros2 run <EXECUTABLES[name]>`` in a new process group, signal the group after
    ``delay_s`` and class how it ended (see the module doc). Never leaves a process behind.
    ``via_launch``: run the entry point through ``gait_sim_node.spin.launch`` in a plain
    interpreter instead (what a light console-script module would do)."""
    ros2 = shutil.which("ros2")
    if ros2 is None:
        raise RuntimeError("no ros2 on PATH: . ./env.sh")
    if command is not None:
        cmd = [ros2, "run", *command]
    elif via_launch:
        code = ("import sys; from gait_sim_node.spin import launch; "
                f"sys.argv[0] = {EXECUTABLES[name][1]!r}; sys.exit(launch({ENTRY_POINTS[name]!r}))")
        cmd = [sys.executable, "-c", code, *extra_args]
    else:
        cmd = [ros2, "run", *EXECUTABLES[name], *extra_args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env if env is not None else ros_env(), start_new_session=True)
    pgid = proc.pid
    try:
        time.sleep(delay_s)
        t0 = time.monotonic()
        if proc.poll() is None:
            os.killpg(pgid, sig)
        elif command is not None:       # a tool that finished before the signal
            output, _ = proc.communicate()
            return Outcome(name, delay_s, "done", proc.returncode, 0.0, output)
        try:
            output, _ = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            # a second SIGINT: the handlers of gait_sim_node.spin treat it as "exit now" (130) if
            # they saw the first one; a clean 0 means the first never reached them
            os.killpg(pgid, signal.SIGINT)
            try:
                output, _ = proc.communicate(timeout=5.0)
            except subprocess.TimeoutExpired:
                _kill_group(pgid)
                output, _ = proc.communicate()
                return Outcome(name, delay_s, "hang", None, timeout_s, output)
            kind = "lost_before_main" if proc.returncode == 0 and "Traceback" not in output else "hang"
            return Outcome(name, delay_s, kind, proc.returncode, timeout_s, output)
        exit_s = time.monotonic() - t0
        # ros2 run has exited: every process of its group must be gone too (a short grace
        # for a child that is finishing its exit right now)
        grace = time.monotonic() + 2.0
        while _group_alive(pgid) and time.monotonic() < grace:
            time.sleep(0.05)
        if _group_alive(pgid):
            kind = "orphan"
        elif "Traceback" in output:
            kind = "before_main" if command is None and raised_before_main(output) else "traceback"
        elif proc.returncode not in CLEAN_CODES:
            kind = "bad_exit"
        else:
            kind = "clean"
        return Outcome(name, delay_s, kind, proc.returncode, exit_s, output)
    finally:
        _kill_group(pgid)
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def delays(seed, runs: int, lo: float = 0.2, hi: float = 4.0) -> list:
    rng = random.Random(seed)
    return [round(rng.uniform(lo, hi), 3) for _ in range(runs)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="stress_sigint.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=50, help="start-ups per executable")
    p.add_argument("--seed", type=int, default=0, help="seed of the random delays")
    p.add_argument("--min-delay", type=float, default=0.2)
    p.add_argument("--max-delay", type=float, default=4.0)
    p.add_argument("--timeout", type=float, default=10.0, help="seconds after the signal before a run is a hang")
    p.add_argument("--exe", nargs="*", default=None, choices=list(EXECUTABLES) + list(CLI_TOOLS),
                   help="executables (default: every node executable; with --cli every tool)")
    p.add_argument("--cli", action="store_true", help="the command-line tools (CLI_TOOLS) instead of the nodes")
    p.add_argument("--bag", default=None, help="the bag of replay / bag_info (default: the newest under bags/)")
    p.add_argument("--show", type=int, default=2, help="outputs of the first N non-clean runs per executable")
    p.add_argument("--launch", action="store_true",
                   help="start each entry point through gait_sim_node.spin.launch (handlers before the "
                        "imports) in `python -c` instead of `ros2 run`")
    args = p.parse_args(argv)
    if args.runs < 1 or not 0 <= args.min_delay <= args.max_delay or args.timeout <= 0:
        p.error("need --runs >= 1, 0 <= --min-delay <= --max-delay and --timeout > 0")
    if shutil.which("ros2") is None:
        print("stress_sigint.py: no ros2 on PATH (. ./env.sh)", file=sys.stderr)
        return 2
    if args.exe is None:
        args.exe = list(CLI_TOOLS) if args.cli else list(EXECUTABLES)
    bag = args.bag or _newest_bag()
    tmp_root = tempfile.mkdtemp(prefix="stress_sigint_")
    env = ros_env()
    print(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, {args.runs} start-ups per executable, SIGINT to the "
          f"process group after {args.min_delay}-{args.max_delay} s (seed {args.seed}), timeout {args.timeout} s"
          + (", through spin.launch" if args.launch else ", through ros2 run"),
          flush=True)
    all_clean = True
    try:
        for name in args.exe:
            counts = collections.Counter()
            bad, exit_times = [], []
            t0 = time.monotonic()
            for k, delay in enumerate(delays(f"{args.seed}:{name}", args.runs, args.min_delay, args.max_delay)):
                command = None
                if name in CLI_TOOLS:
                    package, exe, extra = CLI_TOOLS[name]
                    tmp = os.path.join(tmp_root, f"{name}{k}")
                    command = [package, exe, *(a.format(tmp=tmp, bag=bag) for a in extra)]
                out = interrupt_once(name, delay, timeout_s=args.timeout, env=env, via_launch=args.launch,
                                     command=command)
                counts[out.kind] += 1
                if out.kind != "hang":
                    exit_times.append(out.exit_s)
                if out.kind != "clean":
                    bad.append(out)
                    print(f"  {name}: {out.kind} after {delay:.2f} s (exit code {out.returncode})", flush=True)
            slowest = f"{max(exit_times):.1f}" if exit_times else "-"
            kinds = CLI_OUTCOMES if name in CLI_TOOLS else OUTCOMES
            all_clean &= counts["clean"] + counts["done"] == args.runs
            print(f"{name:13s} " + "  ".join(f"{kind} {counts[kind]:2d}" for kind in kinds)
                  + f"   slowest exit {slowest} s   ({time.monotonic() - t0:.0f} s)", flush=True)
            for out in bad[:args.show]:
                lines = out.output.strip().splitlines()
                text = "\n".join(lines if len(lines) <= 50 else lines[:20] + ["    [...]"] + lines[-29:])
                print(f"---- {name}, {out.kind}, SIGINT after {out.delay_s:.2f} s:\n{text}\n----", flush=True)
    except KeyboardInterrupt:
        print("stress_sigint.py: interrupted", file=sys.stderr)
        return 130
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return 0 if all_clean else 1


def _newest_bag() -> str:
    bags = sorted((p for p in pathlib.Path(__file__).resolve().parents[1].glob("bags/*/metadata.yaml")),
                  key=lambda p: p.stat().st_mtime)
    return str(bags[-1].parent) if bags else "bags/none"


if __name__ == "__main__":
    sys.exit(main())
