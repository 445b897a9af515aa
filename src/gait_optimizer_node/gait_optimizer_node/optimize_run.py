"""The rclpy side of the ``optimize`` client (argument parsing is in optimize_client.py)."""
from __future__ import annotations

import math
import sys
import time


def run_client(args) -> int:
    import rclpy
    from rclpy.action import ActionClient
    from tqdm import tqdm

    from gait_interfaces.action import OptimizeGait
    from gait_optimizer_node.goals import GoalError, resolve_goal

    goal = OptimizeGait.Goal(method=args.method, delta_alpha=args.delta_alpha, candidates=max(0, args.candidates),
                             step_size=args.step_size, max_iterations=max(0, args.max_iterations),
                             seed=max(0, args.seed), repetitions=max(0, args.repetitions),
                             run_name=args.run_name, max_workers=max(0, args.workers),
                             balance=args.balance, stabilizer=args.stabilizer)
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

    rclpy.init()
    node = rclpy.create_node("optimize_client")
    client = ActionClient(node, OptimizeGait, "/optimize_gait")
    bar = None
    try:
        deadline = time.monotonic() + args.server_timeout
        while not client.server_is_ready():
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
        rclpy.spin_until_future_complete(node, send)
        handle = send.result()
        if handle is None or not handle.accepted:
            bar.close()
            print("optimize: the server rejected the goal (another optimisation running? see its log)",
                  file=sys.stderr)
            return 4
        result_future = handle.get_result_async()
        cancelled = False
        while not result_future.done():
            try:
                rclpy.spin_once(node, timeout_sec=0.1)
            except KeyboardInterrupt:
                if not cancelled:
                    cancelled = True
                    bar.write("Ctrl-C: cancelling, waiting for the best stable gait so far (Ctrl-C again to quit)")
                    handle.cancel_goal_async()
                else:
                    raise
        bar.close()
        wrapped = result_future.result()
        res = wrapped.result
        status = {4: "succeeded", 5: "canceled", 6: "aborted"}.get(wrapped.status, str(wrapped.status))
        print_result(res, status)
        return 0 if wrapped.status in (4, 5) else 1
    except KeyboardInterrupt:
        print("\noptimize: interrupted", file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
        client.destroy()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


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
