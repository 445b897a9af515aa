"""The pool across hosts (issue 9): the README's multi-host recipe, with two network namespaces
standing in for two hosts.

Host A (network namespace ``gmh<pid>a``) runs ``graph --workers 1 --external-workers /remote``,
host B (``gmh<pid>b``) one more worker, ``sim --ros-args -r __ns:=/remote``. The namespaces
have nothing but a loopback and one veth pair between them (10.77.x.1/24 and .2/24), so all DDS
traffic - multicast discovery with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` and the data, forced
onto UDP (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: no shared memory between the "hosts") - goes
over that link and never onto the machine's network. An OptimizeGait client on host A must get a
result whose trials ran on both workers, judged by host A's monitor and recorded in its bag.

Needs root and ``ip netns`` (CI has both); skipped with the reason otherwise.
"""
from __future__ import annotations

import os
import pathlib
import re
import shutil
import signal
import subprocess
import time

import pytest

ROS2 = shutil.which("ros2")
IP = shutil.which("ip")


def _run(*args, check=True):
    return subprocess.run(list(args), capture_output=True, text=True, check=check, timeout=30)


def _netns_usable() -> str:
    """'' when network namespaces can be made here, else why not."""
    if ROS2 is None:
        return "no ros2 on PATH: run ./setup.sh and . ./env.sh"
    if IP is None:
        return "no 'ip' command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"gmhprobe{os.getpid()}"
    made = _run(IP, "netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"'ip netns add' failed: {made.stderr.strip()}"
    _run(IP, "netns", "del", probe, check=False)
    return ""


WHY_NOT = _netns_usable()
pytestmark = pytest.mark.skipif(bool(WHY_NOT), reason=WHY_NOT or "-")


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair: ``(name_a, name_b)``; removed afterwards."""
    tag = os.getpid() % 100000
    a, b = f"gmh{tag}a", f"gmh{tag}b"
    va, vb = f"gmh{tag}va", f"gmh{tag}vb"
    subnet = f"10.77.{tag % 250}"
    try:
        _run(IP, "netns", "add", a)
        _run(IP, "netns", "add", b)
        _run(IP, "link", "add", va, "type", "veth", "peer", "name", vb)
        _run(IP, "link", "set", va, "netns", a)
        _run(IP, "link", "set", vb, "netns", b)
        for ns, dev, host in ((a, va, 1), (b, vb, 2)):
            _run(IP, "-n", ns, "addr", "add", f"{subnet}.{host}/24", "dev", dev)
            _run(IP, "-n", ns, "link", "set", "lo", "up")
            _run(IP, "-n", ns, "link", "set", dev, "up", "multicast", "on")
            _run(IP, "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)     # DDS discovery multicast
        yield a, b
    finally:
        for ns in (a, b):
            _run(IP, "netns", "del", ns, check=False)     # deletes the veth pair with it


def _host_env(tmp_path: pathlib.Path) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(60 + os.getpid() % 40), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
               FASTDDS_BUILTIN_TRANSPORTS="UDPv4", ROS_LOG_DIR=str(tmp_path / "ros_log"))
    env.pop("ROS_STATIC_PEERS", None)
    return env


def _start(ns: str, args: list, env: dict, log: pathlib.Path) -> subprocess.Popen:
    return subprocess.Popen([IP, "netns", "exec", ns, *args], env=env, stdin=subprocess.DEVNULL,
                            stdout=open(log, "wb"), stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return proc.returncode


def _wait_for(path: pathlib.Path, text: str, proc: subprocess.Popen, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in path.read_text(errors="replace"):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.2)
    return False


def test_a_worker_on_another_host_joins_the_pool(two_hosts, tmp_path):
    host_a, host_b = two_hosts
    env = _host_env(tmp_path)
    bags = tmp_path / "bags"
    graph_log, sim_log, client_log = tmp_path / "graph.log", tmp_path / "remote_sim.log", tmp_path / "client.log"
    graph = _start(host_a, [ROS2, "run", "gait_optimizer_node", "graph", "--workers", "1", "--external-workers",
                            "/remote", "--bag-dir", str(bags)], env, graph_log)
    remote = None
    try:
        assert _wait_for(graph_log, "optimize_gait ready", graph, 90), graph_log.read_text()[-3000:]
        remote = _start(host_b, [ROS2, "run", "gait_sim_node", "sim", "--ros-args", "-r", "__ns:=/remote",
                                 "-p", "seed:=2000"], env, sim_log)
        assert _wait_for(sim_log, "ready: /remote/execute_gait", remote, 60), sim_log.read_text()[-3000:]
        client = subprocess.run(
            [IP, "netns", "exec", host_a, ROS2, "run", "gait_optimizer_node", "optimize", "--method", "hill_climbing",
             "--max-iterations", "3", "--candidates", "4", "--repetitions", "1", "--seed", "3",
             "--run-name", "multi_host"], env=env, capture_output=True, text=True, timeout=600)
        client_log.write_text(client.stdout + client.stderr)
        assert client.returncode == 0, (client.stdout + client.stderr)[-3000:]
    finally:
        codes = {"graph": _stop(graph)}
        if remote is not None:
            codes["remote sim"] = _stop(remote)
    assert codes == {"graph": 0, "remote sim": 0}, (codes, graph_log.read_text()[-2000:])
    # both workers ran trials: the run's summary counts them per worker
    summary = (bags / "multi_host" / "summary.txt").read_text()
    per_worker = dict(re.findall(r"(/\w*): (\d+) trials?", summary))      # "/" = host A's worker (root namespace)
    assert int(per_worker.get("/remote", 0)) >= 1 and int(per_worker.get("/", 0)) >= 1, summary
    # host A's monitor judged the remote worker's runs, and host A's recorder has its series
    from gait_recorder.recording import deserialize, summarize
    topics = {t.name: t.count for t in summarize(bags / "multi_host").topics}
    assert topics.get("/remote/foot_pressure_series", 0) >= 1, topics
    assert topics.get("/remote/joint_states", 0) >= 1, topics         # rebuilt from its robot_state_series
    verdicts = deserialize(bags / "multi_host", "/stability_verdict")
    assert any(v.trial_id in {s.trial_id for s in deserialize(bags / "multi_host", "/remote/foot_pressure_series")}
               for v in verdicts)
