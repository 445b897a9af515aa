"""How every node executable of the workspace runs: signals, spinning and a clean shutdown.

``ros2 run gait_sim_node sim``, ``mocap_preprocessor_node preprocessor``, ``stability_monitor_node
monitor``, ``gait_optimizer_node optimizer`` and ``gait_optimizer_node graph`` all have the same
``main()``, the shape of ros2/examples' minimal_action_server (init, make the nodes, spin; a
KeyboardInterrupt or an ExternalShutdownException is a normal end; the nodes are destroyed and
the context is shut down whatever happened)::

    def main(args=None) -> int:
        from gait_sim_node.spin import run_main
        return run_main("ros2 run gait_sim_node sim", lambda opts: [SimNode()], args)

Exit codes: 0 after Ctrl-C or SIGTERM (or any other end of the context); 2 for bad arguments or
parameters (one line on stderr, no traceback); 1 when a node cannot start for another reason or
a node's executor died; 128 + the signal number when a second Ctrl-C / SIGTERM (more than
REPEAT_WINDOW_S after the first) ends the process at once, without a clean shutdown: the way
out of a shutdown that waits for a callback which never returns (``main_job.sh`` sends SIGTERM
10 s after its SIGINT).

Signals (issue 10). A Python signal handler runs in the main thread between two bytecodes,
wherever that thread happens to be: possibly inside rclpy holding a Context's lock
(``rclpy.ok()``, ``Executor.__init__`` -> ``Context.on_shutdown``), or inside a
``threading.Event``'s condition. A handler that then calls ``rclpy.try_shutdown()`` (or sets an
Event) waits for a lock its own thread holds, forever. So the handlers here only store plain
attributes (:data:`SIGNALS`): no lock, no rclpy call, no print. The main thread polls them
(:func:`stop_requested`, every 0.1 s in :func:`spin_nodes`) and does the rest itself: it ends
the context, then shuts the executors and nodes down in order. A signal that arrives before the
executors exist (during ``rclpy.init`` or node construction) is seen right after, and the
nodes are destroyed without being spun.

Entry points. A console script imports its entry point's module before it calls anything, so
every executable's ``console_scripts`` entry names a light function of its package's
``entry_points.py`` that calls :func:`launch` (node executables) or :func:`launch_cli`
(command-line tools) with the real ``main``: the handlers exist before MuJoCo, SciPy or rclpy
are imported. What remains is the console script's own start (interpreter, ``site``,
``importlib.metadata``, about 0.1-0.2 s), where Python's default handler still applies.

This module is in the lowest package so that every node package can use it (they all depend
on gait_sim_node); it imports rclpy only inside functions.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import time

#: Two deliveries of a signal closer than this are one Ctrl-C: a terminal's Ctrl-C reaches the
#: whole process group, and ``ros2 run`` forwards it to its child as well.
REPEAT_WINDOW_S = 0.5


class SignalState:
    """What the handlers have seen. Written only by :func:`_on_signal` (plain stores)."""

    def __init__(self) -> None:
        self.count = 0            # deliveries, duplicates within REPEAT_WINDOW_S merged
        self.first = 0            # number of the first signal (0 = none yet)
        self.last = 0             # number of the latest signal
        self.last_s = 0.0         # time.monotonic() of the latest counted delivery
        self.force_exit = True    # a second signal ends the process at once (os._exit)


SIGNALS = SignalState()
HANDLED = (signal.SIGINT, signal.SIGTERM)


def _count_delivery(signum) -> int:
    """Record one delivery in :data:`SIGNALS`: its count (1 = the first signal), or 0 for the
    duplicate of the previous one (within REPEAT_WINDOW_S). Plain stores only (handler-safe)."""
    s = SIGNALS
    now = time.monotonic()
    if s.count and now - s.last_s < REPEAT_WINDOW_S:
        return 0
    s.count += 1
    s.last, s.last_s = signum, now
    if s.count == 1:
        s.first = signum
    return s.count


def _exit_now(signum, text: bytes) -> None:
    try:
        os.write(2, text)
    except OSError:
        pass
    os._exit(128 + signum)


def _on_signal(signum, _frame) -> None:
    # Runs between two bytecodes of the main thread, which may hold any lock right now: no
    # lock, no rclpy, no print (sys.stderr has a lock); os.write / os._exit are plain syscalls.
    if _count_delivery(signum) > 1 and SIGNALS.force_exit:
        _exit_now(signum, b"second signal: exiting now, without a clean shutdown\n")


def install_signal_handlers(force_exit: bool = True) -> bool:
    """Route SIGINT and SIGTERM to :data:`SIGNALS`. Only the main thread can install handlers:
    elsewhere this does nothing and returns False. ``force_exit``: a second signal ends the
    process at once (nodes); False leaves it to the caller (the ``optimize`` client counts them).

    The handlers stay installed afterwards: a late duplicate (``ros2 run`` forwards the
    terminal's Ctrl-C) must not raise KeyboardInterrupt while the interpreter exits.
    Installing them again keeps what they have seen (a signal during the imports between an
    early installation and ``run_main`` is not lost).
    """
    if threading.current_thread() is not threading.main_thread():
        return False
    if any(signal.getsignal(sig) is not _on_signal for sig in HANDLED):
        SIGNALS.__init__()
    SIGNALS.force_exit = force_exit
    for sig in HANDLED:
        signal.signal(sig, _on_signal)
    return True


def stop_requested() -> int:
    """The number of the first SIGINT / SIGTERM received since the handlers were installed, 0 if none."""
    return SIGNALS.first


class UsageError(Exception):
    """Bad command-line or ROS arguments: reported in one line, exit code 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line (``<prog>: error: <message> (see --help)``), exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def ros2_run_prog(executable: str, package: str) -> str:
    """``ros2 run <package> <executable>`` for help and error lines. An executable installed under
    two packages (``replay``: gait_optimizer_node and gait_recorder) names the one it was started
    from, when its path tells (``install/<pkg>/lib/<pkg>/<executable>``); else ``package``."""
    import pathlib
    here = pathlib.Path(sys.argv[0] if sys.argv and sys.argv[0] else "")
    if here.name == executable and here.parent.name and here.parent.parent.name == "lib":
        package = here.parent.name
    return f"ros2 run {package} {executable}"


def node_parser(prog: str, description: str = "") -> ArgumentParser:
    """The parser of a node executable: no options of its own (only -h); node settings are ROS
    parameters and remappings after ``--ros-args``."""
    return ArgumentParser(prog=prog, description=description,
                          epilog="Node settings are ROS arguments: --ros-args -p NAME:=VALUE -r FROM:=TO ...")


def non_ros_args(argv: list) -> list:
    """``argv`` (program name first) without its ROS arguments; UsageError when they are malformed."""
    from rclpy.utilities import remove_ros_args
    try:
        return remove_ros_args(list(argv))
    except Exception as exc:      # rclpy's RCLInvalidROSArgsError
        raise UsageError(f"invalid ROS arguments: {_first_line(exc)}") from None


def bad_argument_errors() -> tuple:
    """Exceptions that mean "bad arguments or parameters" when a node is constructed."""
    from rclpy.exceptions import NameValidationException, ParameterException
    return (UsageError, ValueError, ParameterException, NameValidationException)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def init_ros(args=None) -> None:
    """``rclpy.init`` without rclpy's signal handlers (ours only set flags, see the module doc);
    UsageError when the ROS arguments are malformed."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    argv = sys.argv if args is None else list(args)
    non_ros_args(argv)            # one clear line for malformed --ros-args (rcl's own is cryptic)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)


async def run_in_thread(node, fn, *args, name: str = "work"):
    """``await`` this in a callback (an action's execute callback, made ``async``) to run
    ``fn(*args)`` on a thread of its own and get its result (or exception): the node's
    SingleThreadedExecutor keeps serving the node's other callbacks - goal and cancel requests,
    result requests, subscriptions - while ``fn`` blocks.

    Why not a MultiThreadedExecutor, the usual way to let a callback block: rclpy 7.1.6's
    re-queues a callback that waits in its thread pool and then returns from the wait at once,
    over and over, while holding the GIL (ros2/rclpy#1452, fixed upstream by ros2/rclpy#1547,
    which 7.1.6 does not have). Measured (``benchmarks/bench_graph.py``, 2026-12-25): the
    optimizer's MultiThreadedExecutor woke about 2,000 times per trial with nothing ready and
    starved the sim worker of the same process (whole graph in one process, 1 worker: 0.46
    evaluations/s with it, 1.38 with SingleThreadedExecutors).
    """
    from rclpy.task import Future
    done = Future()

    def target() -> None:
        try:
            done.set_result(fn(*args))
        except BaseException as exc:  # handed to the awaiting callback
            done.set_exception(exc)
        finally:
            executor = node.executor  # resume the callback now, not at the executor's next wake
            if executor is not None:
                try:
                    executor.wake()
                except Exception:     # the executor was shut down meanwhile: nobody to resume
                    pass

    threading.Thread(target=target, name=name, daemon=True).start()
    return await done


class NodeThreads:
    """Spin each node with a SingleThreadedExecutor of its own, each in a daemon thread of its
    own (the layout of ``gait_optimizer_node.graph.GraphExecutors``, which says why). Callbacks
    that block run their work with :func:`run_in_thread`, so no node needs more than one
    executor thread."""

    def __init__(self, nodes):
        from rclpy.executors import SingleThreadedExecutor
        self.nodes = list(nodes)
        self.executors = []
        self.threads = []
        self.errors = []
        for node in self.nodes:
            ex = SingleThreadedExecutor(context=node.context)
            ex.add_node(node)
            self.executors.append(ex)

    def _spin(self, executor) -> None:
        from rclpy.executors import ExternalShutdownException
        try:
            executor.spin()
        except ExternalShutdownException:
            pass
        except Exception as exc:
            if not executor.context.ok():
                # Ctrl-C ended the context while a callback ran: its publish then fails ("context
                # is invalid"; seen in the preprocessor 0.9 s after a SIGINT). A shutdown, not a bug.
                return
            # a node's bug: say it, the main thread then shuts down
            self.errors.append(exc)
            import traceback
            traceback.print_exc()

    def start(self) -> "NodeThreads":
        for node, ex in zip(self.nodes, self.executors):
            t = threading.Thread(target=self._spin, args=(ex,), name=f"spin:{node.get_name()}", daemon=True)
            t.start()
            self.threads.append(t)
        return self

    def alive(self) -> bool:
        return all(t.is_alive() for t in self.threads)

    def shutdown(self, timeout_s: float = 5.0) -> None:
        # Once the context is shut down (spin_nodes does that first) each spin ends by itself
        # after its current callback: wait for that first (``timeout_s`` in all). rclpy's
        # Executor.shutdown() destroys the executor's guard condition without waiting for a
        # spin still running in another thread (Jazzy skips that wait), whose next handler then
        # fails on it: "InvalidHandle: cannot use Destroyable because destruction was requested"
        # (seen on a Ctrl-C of `graph`, exit code 1).
        deadline = time.monotonic() + timeout_s
        for node, t in zip(self.nodes, self.threads):
            if not node.context.ok():
                t.join(timeout=max(0.0, deadline - time.monotonic()))
        for ex in self.executors:
            ex.shutdown(timeout_sec=timeout_s)
        for t in self.threads:
            t.join(timeout=timeout_s)
        for node in self.nodes:
            node.destroy_node()


def spin_nodes(nodes, runner=None, poll_s: float = 0.1) -> int:
    """Spin ``nodes`` until SIGINT / SIGTERM (see the module doc), the end of the context or the
    death of an executor thread; then end the context and shut the executors and nodes down in
    order (``runner.shutdown``). ``runner(nodes)`` makes the object that spins them (``start``,
    ``alive``, ``shutdown``, ``errors``), :class:`NodeThreads` by default. Returns 0, or 1 when
    an executor died of an exception. Nodes are destroyed in every case."""
    import rclpy
    nodes = list(nodes)
    spinner = None
    try:
        if nodes and not stop_requested() and rclpy.ok():
            spinner = (runner or NodeThreads)(nodes)
            spinner.start()
            while not stop_requested() and rclpy.ok() and spinner.alive():
                time.sleep(poll_s)
    finally:
        rclpy.try_shutdown()      # the main thread, outside any rclpy lock: wakes every executor
        if spinner is not None:
            spinner.shutdown()
        else:                     # stopped before the executors existed
            for node in nodes:
                node.destroy_node()
    return 1 if spinner is not None and getattr(spinner, "errors", None) else 0


def run_main(prog: str, make_nodes, args=None, *, parser: argparse.ArgumentParser | None = None,
             runner=None) -> int:
    """The ``main()`` of a node executable: parse, init, make the nodes, spin, shut down.

    ``prog``: the command (``ros2 run <package> <executable>``) for help and error lines.
    ``make_nodes(opts)``: the nodes to spin, from the parsed non-ROS arguments ``opts``
    (``parser``'s, default :func:`node_parser`: no options). ``args``: the whole command line,
    program name first (default ``sys.argv``), ROS arguments included. ``runner``: how the nodes
    are spun (:func:`spin_nodes`, default :class:`NodeThreads`).
    Returns the exit code (see the module doc); ``--help`` and argparse errors exit from here.
    """
    argv = sys.argv if args is None else list(args)
    install_signal_handlers()
    parser = parser if parser is not None else node_parser(prog)
    from rclpy.executors import ExternalShutdownException
    import rclpy
    try:
        opts = parser.parse_args(non_ros_args(argv)[1:])
        init_ros(argv)
    except UsageError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:     # only before the handlers were installed: a normal end
        return 0
    except Exception as exc:      # rcl could not initialise (environment, middleware)
        print(f"{prog}: cannot initialise ROS: {_first_line(exc)}", file=sys.stderr)
        return 1
    try:
        nodes = [] if stop_requested() else list(make_nodes(opts))
        return spin_nodes(nodes, runner=runner)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except bad_argument_errors() as exc:
        print(f"{prog}: {_first_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:
        print(f"{prog}: cannot start: {type(exc).__name__}: {_first_line(exc)}", file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown()


def _resolve(target: str):
    """The object named by ``"package.module:attr[.attr]"`` (a console script's entry point)."""
    import importlib
    module, _, name = target.partition(":")
    obj = importlib.import_module(module)
    for part in filter(None, name.split(".")):
        obj = getattr(obj, part)
    return obj


def _import_watched(target: str, on_stop):
    """:func:`_resolve` ``target`` while a daemon thread polls :func:`stop_requested` (every
    0.05 s) and calls ``on_stop(signum)`` when a signal came: an import of seconds (MuJoCo,
    SciPy) cannot be interrupted from the main thread, and a process stopped before its
    ``main()`` holds nothing yet (``on_stop`` ends it with ``os._exit``)."""
    importing = [True]

    def watch():
        while importing[0]:
            if stop_requested():
                on_stop(stop_requested())
            time.sleep(0.05)

    threading.Thread(target=watch, name="stop-while-importing", daemon=True).start()
    try:
        return _resolve(target)
    finally:
        importing[0] = False


def launch(target: str, headless: bool = True) -> int:
    """Call ``"package.module:function"`` with the handlers installed before it is imported:
    the entry point of every node executable (each package's ``entry_points.py``).

    A console script imports its entry point's module before it can call ``main()``. For the
    node executables that import takes 0.2-1.6 s (MuJoCo, SciPy), and a Ctrl-C meanwhile meets
    Python's default handler: a KeyboardInterrupt traceback that no ``main()`` can catch (or,
    inside a C extension's import, a KeyboardInterrupt swallowed there: a lost Ctrl-C). An
    entry point whose module is light and calls ``launch("gait_sim_node.sim_node:main")`` has
    the flag-only handlers in place from its first moment: a SIGINT / SIGTERM during the import
    ends the process at once with exit code 0 (nothing has started yet), one after it is seen
    by ``run_main`` (a clean shutdown). ``headless``: :func:`headless_mujoco` first.
    """
    install_signal_handlers()
    if headless:
        headless_mujoco()
    main = _import_watched(target, lambda signum: os._exit(0))
    return main()


def _interrupt_once(signum, _frame) -> None:
    # the CLIs' SIGINT handler: Python's default (KeyboardInterrupt), with the duplicate of a
    # Ctrl-C merged (see _on_signal) and a second Ctrl-C ending the process at once
    n = _count_delivery(signum)
    if n == 1:
        raise KeyboardInterrupt
    if n > 1:
        _exit_now(signum, b"second signal: exiting now\n")


@contextlib.contextmanager
def children_ignore_sigint():
    """Start worker processes (``multiprocessing``'s spawn pools, subprocesses) inside this block
    and they ignore SIGINT for life: SIGINT's disposition is SIG_IGN meanwhile, which ``exec``
    keeps, and a Python started that way installs no KeyboardInterrupt handler. A terminal's
    Ctrl-C reaches the whole process group; without this every worker prints a
    KeyboardInterrupt traceback of its own (often mid-import, before any pool initializer could
    ignore it). The tool that started them handles the Ctrl-C and ends them
    (``Pool.terminate`` sends SIGTERM). SIGINT is also blocked in this thread meanwhile, so one
    that comes now usually stays pending and reaches the restored handler afterwards. Only in
    the main thread (elsewhere it does nothing)::

        with children_ignore_sigint():
            pool = multiprocessing.get_context("spawn").Pool(workers)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


def launch_cli(target: str, prog: str = "", headless: bool = True) -> int:
    """Call the ``main()`` of a command-line tool (``"package.module:main"``) so that Ctrl-C at
    any moment ends it with one line (``<prog>: interrupted``) and exit code 130, or with what
    its ``main()`` makes of a KeyboardInterrupt; never with a traceback.

    - While ``target`` is imported, the flag-only handlers (:func:`install_signal_handlers`)
      are in place and a signal ends the process at once (exit code 128 + the signal number).
    - While ``main()`` runs, SIGINT raises KeyboardInterrupt as Python's default handler does,
      but once: the duplicate a terminal's Ctrl-C brings through ``ros2 run`` is merged
      (:data:`REPEAT_WINDOW_S`), and a second Ctrl-C exits at once. SIGTERM has its default
      action. A tool may install handlers of its own (the ``optimize`` client does).
    - Afterwards the flag-only handlers are back: a late duplicate while the interpreter exits
      prints nothing.

    ``headless``: :func:`headless_mujoco` first (False for a tool that renders).
    """
    prog = prog or os.path.basename(sys.argv[0] or target)
    line = f"{prog}: interrupted\n".encode()

    def stop(signum):
        try:
            os.write(2, line)
        except OSError:
            pass
        os._exit(128 + signum)

    install_signal_handlers()
    if headless:
        headless_mujoco()
    main = _import_watched(target, stop)
    if stop_requested():
        stop(stop_requested())
    if threading.current_thread() is threading.main_thread():
        SIGNALS.__init__()
        signal.signal(signal.SIGINT, _interrupt_once)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        return main()
    except BaseException as exc:
        if not interrupted_by(exc):
            raise
        print(line.decode().rstrip(), file=sys.stderr, flush=True)
        return 130
    finally:
        install_signal_handlers()


def interrupted_by(exc: BaseException) -> bool:
    """Is ``exc`` a KeyboardInterrupt, or an exception a KeyboardInterrupt caused? A C
    extension's module initialisation turns one into ``ImportError: initialization failed``
    (``import mujoco`` inside a tool's ``main()``, Ctrl-C meanwhile)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def headless_mujoco() -> None:
    """``MUJOCO_GL=disable`` unless the environment chose a backend: for the executables that
    simulate but never render (all but ``render``). Otherwise ``import mujoco`` loads its GLFW
    context, whose ``glfw`` package starts a second Python (``python -c``, a library version
    check) at every import: 0.1-0.3 s more start-up, and a Ctrl-C meanwhile made that child
    print a traceback of its own (``BrokenPipeError``, ``init_import_site``). The environment
    is inherited: worker processes and the graph's node processes simulate headless too."""
    os.environ.setdefault("MUJOCO_GL", "disable")
