"""Test-wide set-up: an isolated DDS domain per test session and the shared-data locator."""
import os
import pathlib

import pytest

# Each pytest process gets its own ROS domain so concurrent test runs on one machine never
# see each other's topics; discovery stays on localhost.
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "osmesa")

PROJECT_ROOT = pathlib.Path(__file__).resolve().parent
SHARED = pathlib.Path(os.environ.get("GAIT_SHARED_DIR", PROJECT_ROOT.parent / "shared"))


@pytest.fixture(scope="session")
def shared_dir() -> pathlib.Path:
    """``../shared`` (CI has it; a user's clone may not: then the test is skipped)."""
    if not SHARED.is_dir():
        pytest.skip(f"shared data directory {SHARED} is absent (set GAIT_SHARED_DIR); "
                    "this test reads real recordings / HOAP-2 data from it")
    return SHARED


@pytest.fixture(scope="session")
def project_root() -> pathlib.Path:
    return PROJECT_ROOT


@pytest.fixture
def own_domain(monkeypatch) -> int:
    """A ROS domain for one test alone (102-201, never a session's 1-101), for tests whose
    subprocesses must not meet any node another test of this session left discoverable.
    Request it before ``ros_context`` so that the context joins it too."""
    domain = 102 + (os.getpid() + int(os.environ["ROS_DOMAIN_ID"])) % 100
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    return domain


@pytest.fixture
def ros_context():
    """An rclpy context of its own for one test, shut down afterwards."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def spin_until(executor, predicate, timeout_s: float = 10.0) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout_s`` passes (wall time)."""
    import time
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


@pytest.fixture
def spin():
    return spin_until


def wait_for_future(future, timeout_s: float):
    """The result of an rclpy ``future`` that another thread's executor completes; fails the
    test after ``timeout_s`` (wall time)."""
    import threading
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(timeout_s) or future.done(), f"timed out after {timeout_s} s"
    return future.result()


@pytest.fixture
def wait_future():
    return wait_for_future


class ProcTree:
    """A process's tree as /proc shows it (Linux): how process tests find a launcher's nodes."""

    @staticmethod
    def children(pid: int) -> list:
        """pids whose parent is ``pid``."""
        out = []
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                stat = pathlib.Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat[stat.rindex(")") + 2:].split()[1]) == pid:
                out.append(int(entry))
        return out

    @staticmethod
    def cmdline(pid: int) -> str:
        """``pid``'s command line, arguments joined by spaces ("" once it is gone)."""
        try:
            return pathlib.Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            return ""


@pytest.fixture
def proc_tree():
    return ProcTree
