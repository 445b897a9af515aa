"""The rclpy side of the ``optimize`` client (argument parsing is in optimize_client.py)."""
from __future__ import annotations

import math
import signal
import sys
import time


def run_client(args) -> int:
    # Ctrl-C / SIGTERM only set a flag from here on (gait_sim_node.spin, issue 10); the loops
    # below poll it: the first Ctrl-C cancels the goal and waits for the best stable gait so far,
    # a second one (or SIGTERM) cancels it and quits at once (exit code 130 / 143, one line).
    from gait_sim_node import spin
    spin.install_signal_handlers(force_exit=False)

    import rclpy
    from rclpy.action import ActionClient
    from tqdm import tqdm

    from gait_interfaces.action import OptimizeGait
    from gait_optimizer_node.goals import GoalError, resolve_goal

    goal = OptimizeGait.Goal(method=args.method, delta_alpha=args.delta_alpha, candidates=max(0, args.candidates),
                             step_size=args.step_size, max_iterations=max(0, args.max_iterations),
                             seed=max(0, args.seed), repetitions=max(0, args.repetitions),
                             run_name=args.run_name, max_workers=max(0, args.workers),
                             balance=args.balance, stabilizer=args.stabilizer,
                             confirmations=args.confirmations)
    for name, value in (("--candidates", args.candidates), ("--max-iterations", args.max_iterations),
                        ("--seed", args.seed), ("--workers", args.workers), ("--repetitions", args.repetitions)):
        if value < 0:
            print(f"optimize: {name} must be >= 0, got {value}", file=sys.stderr)
            return 2
    try:
        resolved = resolve_goal(goal)
    except GoalError as exc:
        print(f"optimize: invalid goal: {exc}", file=sys.stderr)
        return 2

    from rclpy.executors import ExternalShutdownException
    try:
        spin.init_ros()
    except spin.UsageError as exc:
        print(f"optimize: {exc}", file=sys.stderr)
        return 2
    node = rclpy.create_node("optimize_client")
    client = ActionClient(node, OptimizeGait, "/optimize_gait")
    bar = None
    handle = None
    try:
        deadline = time.monotonic() + args.server_timeout
        while not client.server_is_ready():
            if spin.stop_requested():
                return _leave(node, None, spin.SIGNALS.last, WAITING)
            if time.monotonic() > deadline:
                print("optimize: no /optimize_gait server. Start the graph first: "
                      "ros2 run gait_optimizer_node graph", file=sys.stderr)
                return 3
            rclpy.spin_once(node, timeout_sec=0.1)
        bar = tqdm(total=resolved.max_iterations, desc=resolved.method, unit="it", dynamic_ncols=True)

        def on_feedback(msg):
            fb = msg.feedback
            bar.n = min(fb.iteration, bar.total)
            bar.set_postfix(similarity=f"{fb.similarity:.4f}", evaluations=fb.evaluations, refresh=False)
            bar.refresh()

        send = client.send_goal_async(goal, feedback_callback=on_feedback)
        give_up = None                # a signal while the goal is being sent: wait a little for
        while not send.done():        # the answer, so that an accepted goal can be cancelled
            if spin.stop_requested() and give_up is None:
                give_up = time.monotonic() + 5.0
            if give_up is not None and time.monotonic() > give_up:
                bar.close()
                return _leave(node, None, spin.SIGNALS.last, "before the server answered")
            rclpy.spin_once(node, timeout_sec=0.1)
        handle = send.result()
        if handle is None or not handle.accepted:
            bar.close()
            if spin.stop_requested():
                return _leave(node, None, spin.SIGNALS.last, "")
            print("optimize: the server rejected the goal (another optimisation running? see its log)",
                  file=sys.stderr)
            return 4
        result_future = handle.get_result_async()
        seen = 0
        server_seen = time.monotonic()
        while not result_future.done():
            if client.server_is_ready():
                server_seen = time.monotonic()
            elif time.monotonic() - server_seen > SERVER_GONE_S:
                bar.close()
                print(f"\noptimize: the /optimize_gait server went away ({SERVER_GONE_S:.0f} s unseen) "
                      "before the result came", file=sys.stderr)
                return 1
            if spin.SIGNALS.count > seen:
                seen = spin.SIGNALS.count
                if seen > 1 or spin.SIGNALS.last == signal.SIGTERM:
                    bar.close()
                    return _leave(node, handle, spin.SIGNALS.last, "")
                bar.write("Ctrl-C: cancelling, waiting for the best stable gait so far (Ctrl-C again to quit)")
                handle.cancel_goal_async()
            rclpy.spin_once(node, timeout_sec=0.1)
        bar.close()
        wrapped = result_future.result()
        res = wrapped.result
        status = {4: "succeeded", 5: "canceled", 6: "aborted"}.get(wrapped.status, str(wrapped.status))
        print_result(res, status)
        return 0 if wrapped.status in (4, 5) else 1
    except KeyboardInterrupt:         # only if a handler other than ours raised it
        print("\noptimize: interrupted", file=sys.stderr)
        return 130
    except ExternalShutdownException:
        print("\noptimize: ROS was shut down before the result came", file=sys.stderr)
        return 1
    finally:
        if bar is not None:
            bar.close()
        client.destroy()
        node.destroy_node()
        rclpy.try_shutdown()


WAITING = "while waiting for /optimize_gait"
SERVER_GONE_S = 15.0      # the server unseen this long while a goal runs: it has gone (killed, crashed)


def _leave(node, handle, signum: int, when: str) -> int:
    """Quit after SIGINT / SIGTERM: cancel the running goal (waiting up to 3 s for the server's
    answer), say so in one line; exit code 128 + signal number."""
    import rclpy
    what = "terminated" if signum == signal.SIGTERM else "interrupted"
    line = f"optimize: {what}" + (f" {when}" if when else "")
    if handle is not None:
        cancel = handle.cancel_goal_async()
        deadline = time.monotonic() + 3.0
        while not cancel.done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        line += "; the goal was cancelled" if cancel.done() else "; the goal's cancel request was not answered"
    print(("\n" if when != WAITING else "") + line, file=sys.stderr)   # after the progress bar
    return 128 + (signum or signal.SIGINT)


def print_result(res, status: str) -> None:
    print(f"\nresult: {status} — {res.message}")
    print(f"  similarity (Eq. 4):   {res.similarity:.4f}")
    print(f"  iterations:           {res.iterations}   evaluations: {res.evaluations}")
    print(f"  final gait stable:    {res.stable}")
    s0, s1 = res.initial_lateral_swing, res.optimized_lateral_swing
    if s0 > 0 and math.isfinite(s1):
        print(f"  lateral torso swing:  {s0:.4f} m -> {s1:.4f} m ({100 * (s1 - s0) / s0:+.1f} %)")
    print("  alpha per joint group:")
    for name, a in zip(res.joint_groups, res.alpha):
        print(f"    {name:16s} {a:.3f}")
    print(f"  bag: {res.bag_path}")
