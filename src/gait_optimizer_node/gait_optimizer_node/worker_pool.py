"""The optimizer's pool of simulator workers: run-time discovery and fault-tolerant dispatch.

A worker is any ``<ns>/execute_gait`` action server of type ``gait_interfaces/action/ExecuteGait``
in the ROS graph (``ros2 run gait_sim_node sim --ros-args -r __ns:=/simK``, on this host or on
another one in the same ROS domain). :class:`WorkerPool` finds them with rclpy's graph queries
(``Node.get_node_names_and_namespaces`` + ``rclpy.action.get_action_server_names_and_types_by_node``:
servers only; ``get_action_names_and_types`` would also list names that only a client, e.g. this
node's own, still uses), at most every ``DISCOVERY_PERIOD_S`` while trials run, so a worker started
after the optimizer joins the pool within a second.

Which namespaces are used: the ``sim_namespaces`` patterns (:func:`parse_namespaces`). Each entry
is a namespace (``/sim0``; ``""`` = the root namespace) or an ``fnmatch`` pattern (``*``,
``/sim*``); an empty list means ``["*"]``, every namespace. Listed names are looked up at run time
too: a listed worker that is not up yet joins when it appears, one that is gone is skipped.

A worker is used only while a stability monitor judges it: something other than this node's own
run recorder must subscribe to ``<ns>/foot_pressure_series`` (the trial's verdict comes from
``/stability_verdict``; without a monitor for its namespace no verdict would ever arrive), for
``JOIN_SETTLE_S`` already (the series is volatile: the publisher must have matched the monitor).

Dispatch (:func:`run_trials`): every usable worker gets a trial, and while more trials are
pending than workers are busy, the next one too (``PIPELINE_DEPTH``): it waits in the sim and
starts as the current one ends. The stall timeout counts from when a trial starts running.

Re-dispatch: a trial whose worker is lost (with the one waiting behind it) goes back to the queue with a new
trial id (``<id>-r1``, ``-r2``, ...; same gait, same noise seed) and runs on another worker. Lost
means: the worker's server left the graph; or its goal ended ABORTED / CANCELED without our asking
(``node shutting down ...``: a Ctrl-C'd worker); or no sign of life (goal response, a run's
feedback, the result) for the stall timeout. A SIGKILLed worker stays in the graph until DDS's
participant lease expires (Fast DDS: 20 s, measured), so in practice the stall timeout finds it
first: ``worker_timeout_s`` when > 0, else ``STALL_FACTOR`` x the slowest run seen so far
(at least ``MIN_STALL_S``; ``FIRST_STALL_S`` before any run has been seen). A worker that was
lost is not used again until it has left the graph and come back (a restart) or its abandoned
goal answers after all. Each loss is an :class:`Incident` (the run reports them).
"""
from __future__ import annotations

import collections
import dataclasses
import threading
import time
from typing import Callable, Optional

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient

from gait_optimizer_node.optimizers import OptimizationCancelled
# the one meaning of sim_namespaces (shared with the monitor and the recorder); re-exported
from gait_sim_node.namespaces import explicit, is_pattern, label, matches, parse_namespaces  # noqa: F401

EXECUTE_GAIT_TYPE = "gait_interfaces/action/ExecuteGait"
ACTION_NAME = "execute_gait"
#: s (wall) between two graph queries while trials run.
DISCOVERY_PERIOD_S = 0.5
#: Stall timeout = STALL_FACTOR x the slowest run seen (wall s), at least MIN_STALL_S;
#: FIRST_STALL_S while no run has been seen (a first trial may wait for a busy worker's start-up).
STALL_FACTOR = 4.0
MIN_STALL_S = 10.0
FIRST_STALL_S = 60.0
#: Runs whose wall time the stall timeout looks at (the most recent ones).
RECENT_RUNS = 50
#: A trial lost this many times fails the goal (something else is wrong than one worker).
MAX_ATTEMPTS = 4
#: An unjudged worker (no monitor subscribes to its series) is reported after this long (s).
UNJUDGED_WARN_S = 5.0
#: s a worker must have been judged before its first trial: the graph shows a monitor's new
#: subscription before the worker's publisher has matched it and before the monitor's reader
#: has matched the worker's writer, and the series is volatile (a worker and its monitor
#: started together lost the first run's series without this; with 1 s, still 2 of 11 times in
#: a fresh-clone CI / with both cores busy: the sim's own wait for its publisher's matches,
#: gait_sim_node.sim_node.SERIES_MATCH_WAIT_S, cannot see the reader's side).
JOIN_SETTLE_S = 3.0
#: ExecuteGait goals a worker holds at once: the trial it runs and the next, which waits in the
#: sim (its trials run one at a time). The next goal's 600-point trajectory is then sent,
#: deserialised and accepted while the current trial runs, and the worker starts it as the
#: current one ends: the gap between two trials was 20-30 ms of a 0.4 s trial with depth 1.
PIPELINE_DEPTH = 2


class RequestSafeActionClient(ActionClient):
    """An rclpy ActionClient whose requests cannot lose their response.

    rclpy 7.1.6 (Jazzy) sends a goal / result / cancel request first and registers the request's
    future afterwards; a response that the executor thread takes in between is dropped ("Ignoring
    unexpected goal response") and the future never completes (ros2/rclpy#1123, fixed upstream
    by ros2/rclpy#1308 and its backports, not in 7.1.6). The pool sends from the goal's thread
    while the node's executor takes responses, and with ``PIPELINE_DEPTH`` > 1 a response can
    come back within microseconds: here sending and taking share one lock, which is what the
    upstream fix does inside rclpy. The overridden methods are rclpy's own (the request methods
    the public ``send_goal_async`` / ``ClientGoalHandle.get_result_async`` / ``cancel_goal_async``
    call, and the executor's ``take_data``).
    """

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._request_lock = threading.RLock()

    def take_data(self):
        with self._request_lock:
            return super().take_data()

    def send_goal_async(self, *args, **kw):
        with self._request_lock:
            return super().send_goal_async(*args, **kw)

    def _get_result_async(self, *args, **kw):
        with self._request_lock:
            return super()._get_result_async(*args, **kw)

    def _cancel_goal_async(self, *args, **kw):
        with self._request_lock:
            return super()._cancel_goal_async(*args, **kw)


def discover(node) -> dict:
    """``{namespace: "node_ns/node_name"}`` of every ExecuteGait server in the graph now."""
    from rclpy.action import get_action_server_names_and_types_by_node
    found = {}
    for name, ns in node.get_node_names_and_namespaces():
        try:
            servers = get_action_server_names_and_types_by_node(node, name, ns)
        except Exception:        # the node left between the two queries
            continue
        for action, types in servers:
            if EXECUTE_GAIT_TYPE in types and action.rsplit("/", 1)[-1] == ACTION_NAME:
                found[action[:-len(ACTION_NAME) - 1]] = f"{ns.rstrip('/')}/{name}"
    return found


@dataclasses.dataclass
class Incident:
    """A trial taken from a lost worker and queued again."""
    trial_id: str        # the id it had on the lost worker
    new_trial_id: str    # the id it runs under next
    namespace: str       # the lost worker
    reason: str
    wall_time: float     # time.time() when it happened

    def __str__(self) -> str:
        return f"{self.trial_id} re-dispatched as {self.new_trial_id}: worker {label(self.namespace)} {self.reason}"


class Worker:
    """One ``<ns>/execute_gait`` server: its ActionClient and its standing in the pool."""

    def __init__(self, namespace: str, client):
        self.namespace = namespace
        self.client = client
        self.present = False          # seen by the last discovery
        self.judged = False           # a monitor subscribes to its series
        self.judged_since = None      # monotonic time since when
        self.first_unjudged = None    # monotonic time it was first seen unjudged
        self.warned_unjudged = False
        self.lost_reason = ""         # non-empty: not used (see the module doc)
        self.abandoned = None         # the future of the goal it was lost with
        self.trials = 0               # trials it completed (this node's lifetime)

    @property
    def usable(self) -> bool:
        return (self.present and self.judged and not self.lost_reason
                and time.monotonic() - self.judged_since >= JOIN_SETTLE_S)


class WorkerPool:
    """The workers of ``patterns`` in ``node``'s graph (see the module doc).

    ``ignore_subscribers``: ``(name, namespace)`` of nodes whose subscription to a worker's
    series does not make it judged (this node's own recorder).
    """

    def __init__(self, node, patterns, callback_group=None, ignore_subscribers=()):
        self.node = node
        self.patterns = tuple(patterns)
        self.callback_group = callback_group
        self.ignore = {(n, ns.rstrip("/") or "/") for n, ns in ignore_subscribers}
        self.workers: dict = {}
        self.incidents: list = []
        self._run_walls = collections.deque(maxlen=RECENT_RUNS)
        self._last_refresh = -1e9
        self._lock = threading.Lock()       # refresh: the goal's thread and worker_count callers
        self._destroyed = False
        # Set by whatever the goal's thread waits for (a goal response, a result, a verdict), so
        # that it sleeps until then instead of polling: a 5 ms polling loop on the goal's
        # thread cost the sim worker of the same process half its speed (GIL and a core).
        self._wake = threading.Event()

    # ---- waiting ------------------------------------------------------------------------
    def wake(self, *_args) -> None:
        """Wake the thread in :meth:`sleep` (any thread; usable as a future's done callback)."""
        self._wake.set()

    def arm(self) -> None:
        """Before looking at the state a :meth:`sleep` waits on: a wake after this is kept."""
        self._wake.clear()

    def sleep(self, timeout_s: float) -> None:
        """Until :meth:`wake` (since the last :meth:`arm`) or ``timeout_s``."""
        self._wake.wait(timeout_s)

    # ---- discovery ----------------------------------------------------------------------
    def refresh(self, force: bool = False) -> None:
        """Discover workers (at most every DISCOVERY_PERIOD_S unless ``force``)."""
        with self._lock:
            if not self._destroyed:
                self._refresh(force)

    def _refresh(self, force: bool) -> None:
        now = time.monotonic()
        if not force and now - self._last_refresh < DISCOVERY_PERIOD_S:
            return
        self._last_refresh = now
        found = {ns for ns in discover(self.node) if matches(ns, self.patterns)}
        log = self.node.get_logger()
        for ns in sorted(found - set(self.workers)):
            from gait_interfaces.action import ExecuteGait
            self.workers[ns] = Worker(ns, RequestSafeActionClient(self.node, ExecuteGait, f"{ns}/{ACTION_NAME}",
                                                                  callback_group=self.callback_group))
        for ns, w in self.workers.items():
            was = w.present
            w.present = ns in found
            if was and not w.present:
                log.info(f"sim worker {label(ns)} left the graph")
                if w.lost_reason:          # gone: a worker that comes back is a new one
                    w.lost_reason, w.abandoned = "", None
            if w.abandoned is not None and w.abandoned.done():
                log.info(f"sim worker {label(ns)} answers again: back in the pool")
                w.lost_reason, w.abandoned = "", None
            if w.present:
                judged = self._judged(ns)
                if judged and not w.judged and not w.lost_reason:
                    log.info(f"sim worker {label(ns)} joined the pool")
                if not judged:
                    w.first_unjudged = w.first_unjudged or now
                    if not w.warned_unjudged and now - w.first_unjudged > UNJUDGED_WARN_S:
                        w.warned_unjudged = True
                        log.warning(f"sim worker {label(ns)} is not used: no stability monitor subscribes to "
                                    f"{ns}/foot_pressure_series (start the monitor with it in sim_namespaces)")
                else:
                    w.first_unjudged, w.warned_unjudged = None, False
                w.judged = judged
                w.judged_since = (w.judged_since or now) if judged else None
            else:
                w.judged, w.judged_since = False, None

    def _judged(self, ns: str) -> bool:
        try:
            subs = self.node.get_subscriptions_info_by_topic(f"{ns}/foot_pressure_series")
        except Exception:
            return False
        return any((s.node_name, s.node_namespace.rstrip("/") or "/") not in self.ignore for s in subs)

    def destroy(self) -> None:
        """Destroy every worker's ActionClient (the node is being destroyed)."""
        with self._lock:
            self._destroyed = True
            for w in self.workers.values():
                w.client.destroy()
            self.workers.clear()

    def usable(self) -> list:
        """Workers to send trials to now, by namespace."""
        with self._lock:
            workers = sorted(self.workers.items())
        return [w for ns, w in workers if w.usable and w.client.server_is_ready()]

    def wait(self, should_stop: Callable[[], bool], timeout_s: float, want_all_listed: bool = True) -> int:
        """Wait until a worker is usable and (``want_all_listed``) every explicitly listed
        namespace has a usable worker, or ``timeout_s``; return the usable count (0 = none).
        OptimizationCancelled when ``should_stop()``."""
        deadline = time.monotonic() + timeout_s
        listed = explicit(self.patterns) if want_all_listed else []
        while True:
            if should_stop():
                raise OptimizationCancelled()
            self.refresh(force=True)
            ready = {w.namespace for w in self.usable()}
            if ready and all(ns in ready for ns in listed):
                return len(ready)
            if time.monotonic() > deadline:
                return len(ready)
            time.sleep(0.1)

    def describe(self) -> str:
        """``/sim0 (3 trials), /sim1 (lost: ...)``: every worker seen so far."""
        parts = []
        for ns, w in sorted(self.workers.items()):
            state = f"{w.trials} trials"
            if w.lost_reason:
                state += f", lost: {w.lost_reason}"
            elif not w.present:
                state += ", gone"
            elif not w.judged:
                state += ", not judged by a monitor"
            parts.append(f"{label(ns)} ({state})")
        return ", ".join(parts) or "none"

    # ---- stall timeout ------------------------------------------------------------------
    def note_run_wall(self, seconds: float) -> None:
        self._run_walls.append(float(seconds))

    def stall_timeout(self, configured: float = 0.0) -> float:
        """s without a sign of life after which a worker's trial is re-dispatched."""
        if configured > 0:
            return float(configured)
        if not self._run_walls:
            return FIRST_STALL_S
        return max(MIN_STALL_S, STALL_FACTOR * max(self._run_walls))


@dataclasses.dataclass
class Trial:
    """One ExecuteGait goal to run: ``make_goal(trial_id)`` builds it (the id changes on re-dispatch)."""
    index: int
    trial_id: str
    make_goal: Callable[[str], object]
    attempt: int = 0
    base_id: str = ""

    def __post_init__(self) -> None:
        self.base_id = self.base_id or self.trial_id


class _Slot:
    """A trial on a worker (running, or waiting behind the worker's running trial)."""

    def __init__(self, trial: Trial, worker: Worker, pool: WorkerPool):
        self.trial, self.worker, self.pool = trial, worker, pool
        self.handle = None
        self.result = None
        self.running = False          # the worker's first slot: its trial runs now
        now = time.monotonic()
        self.t_sent = self.t_alive = now
        self.send = worker.client.send_goal_async(trial.make_goal(trial.trial_id), feedback_callback=self._on_feedback)
        self.send.add_done_callback(pool.wake)

    def _on_feedback(self, _msg) -> None:          # executor thread: a run finished
        now = time.monotonic()
        self.pool.note_run_wall(now - self.t_alive)
        self.t_alive = now


def run_trials(pool: WorkerPool, trials: list, *, should_stop: Callable[[], bool],
               on_result: Callable[[Trial, object], None], max_workers: int = 0,
               stall_timeout_s: float = 0.0, wait_s: float = 30.0, poll_s: float = 0.1,
               depth: int = PIPELINE_DEPTH) -> None:
    """Run every trial on the pool's usable workers, at most ``max_workers`` at once (0 = every
    usable worker), each holding up to ``depth`` goals (``PIPELINE_DEPTH``: the one it runs and
    the next); re-dispatch the trials of lost workers (module doc). ``on_result(trial, result)``
    gets each SUCCEEDED ExecuteGait result (the caller then waits for its verdict).
    OptimizationCancelled when ``should_stop()`` (running goals are cancelled); RuntimeError when
    a worker rejects or fails a trial, when a trial is lost MAX_ATTEMPTS times, or when no worker
    is usable for ``wait_s``. Between two looks it sleeps until a goal response or result arrives
    (``WorkerPool.wake``), at most ``poll_s`` (discovery, stall timeouts and cancellation are
    checked at least that often)."""
    log = pool.node.get_logger()
    pending = collections.deque(trials)
    inflight: dict = {}              # namespace -> [_Slot, ...], the running one first
    no_worker_since = None
    try:
        while pending or inflight:
            pool.arm()
            if should_stop():
                raise OptimizationCancelled()
            pool.refresh()
            if pending:
                usable = pool.usable()
                free = [w for w in usable if w.namespace not in inflight]
                room = (max_workers - len(inflight)) if max_workers > 0 else len(free)
                for w in free[:max(0, room)]:
                    if not pending:
                        break
                    inflight[w.namespace] = [_Slot(pending.popleft(), w, pool)]
                # one more goal queued on each busy worker, but only while enough trials are
                # pending for every worker in use: a batch's last trials wait for whichever
                # worker frees first instead of queueing behind one
                for w in usable:
                    slots = inflight.get(w.namespace)
                    if slots is not None and len(slots) < depth and len(pending) >= len(inflight):
                        slots.append(_Slot(pending.popleft(), w, pool))
                if not inflight:
                    no_worker_since = no_worker_since or time.monotonic()
                    if time.monotonic() - no_worker_since > wait_s:
                        raise RuntimeError(f"no usable ExecuteGait server for {wait_s:.0f} s (workers seen: "
                                           f"{pool.describe()}; patterns {list(pool.patterns)})")
                else:
                    no_worker_since = None
            timeout = pool.stall_timeout(stall_timeout_s)
            freed = False
            for ns in list(inflight):
                slots = inflight[ns]
                w = slots[0].worker
                lost = ""
                for slot in list(slots):
                    trial = slot.trial
                    if slot.handle is None and slot.send.done():
                        slot.handle = slot.send.result()
                        if not slot.handle.accepted:
                            raise RuntimeError(f"sim worker {label(ns)} rejected trial {trial.trial_id}")
                        slot.t_alive = time.monotonic()
                        slot.result = slot.handle.get_result_async()
                        slot.result.add_done_callback(pool.wake)
                    if slot.result is None or not slot.result.done():
                        continue
                    wrapped = slot.result.result()
                    if wrapped.status == GoalStatus.STATUS_SUCCEEDED:
                        slots.remove(slot)
                        w.trials += 1
                        on_result(trial, wrapped.result)
                        freed = True
                        continue
                    message = wrapped.result.message
                    if wrapped.status == GoalStatus.STATUS_CANCELED or message.startswith("node shutting down"):
                        lost = f"ended trial {trial.trial_id} early (status {wrapped.status}: {message})"
                        break
                    # a simulator failure is not a stability verdict: stop with its reason
                    raise RuntimeError(f"sim worker {label(ns)} did not execute trial {trial.trial_id} "
                                       f"(status {wrapped.status}): {message}")
                if not slots:
                    del inflight[ns]
                    continue
                now = time.monotonic()
                head = slots[0]
                if not head.running:         # its trial starts now: the stall clock starts with it
                    head.running, head.t_alive = True, now
                if not lost and not w.present:
                    lost = "left the graph"
                elif not lost and now - head.t_alive > timeout:
                    lost = f"gave no sign of life for {now - head.t_alive:.1f} s (stall timeout {timeout:.1f} s)"
                if lost:
                    del inflight[ns]
                    for slot in reversed(slots):      # the waiting ones first: the running one is abandoned
                        _lose(pool, slot, lost, pending, log)
                    freed = True
            if (pending or inflight) and not (freed and pending):
                pool.sleep(poll_s)      # a freed worker with trials pending: dispatch at once
    finally:
        for slots in inflight.values():      # cancelled / failed: stop what still runs
            for slot in slots:
                if slot.handle is not None and slot.handle.accepted:
                    try:
                        slot.handle.cancel_goal_async()
                    except Exception:
                        pass


def _lose(pool: WorkerPool, slot: _Slot, reason: str, pending, log) -> None:
    trial, w = slot.trial, slot.worker
    w.lost_reason = reason
    w.abandoned = slot.result if slot.result is not None else slot.send
    if slot.handle is not None and slot.handle.accepted:
        try:
            slot.handle.cancel_goal_async()
        except Exception:
            pass
    trial.attempt += 1
    if trial.attempt >= MAX_ATTEMPTS:
        raise RuntimeError(f"trial {trial.trial_id} lost {trial.attempt} times (last: worker {label(w.namespace)} "
                           f"{reason})")
    old = trial.trial_id
    trial.trial_id = f"{trial.base_id}-r{trial.attempt}"
    incident = Incident(old, trial.trial_id, w.namespace, reason, time.time())
    pool.incidents.append(incident)
    log.warning(f"{incident}")
    pending.appendleft(trial)
