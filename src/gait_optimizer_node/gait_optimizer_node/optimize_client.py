"""``ros2 run gait_optimizer_node optimize``: the user's client of the /optimize_gait action.

Sends one OptimizeGait goal to a running graph (``ros2 run gait_optimizer_node graph``), shows
a progress bar with the similarity, prints the result (similarity, alpha per joint group,
lateral swing change) and the bag path. Ctrl-C cancels the goal; the server then returns the
best stable gait found so far.
"""
import argparse
import sys

# plain Python and numpy: no rclpy or MuJoCo before --help
from gait_optimizer_node.goals import (DEFAULT_BALANCE, DEFAULT_CONFIRMATIONS, DEFAULT_METHOD, DEFAULT_REPETITIONS,
                                      DEFAULT_STABILIZER, METHODS)
from gait_optimizer_node.optimizers import method_defaults
from gait_optimizer_node.problem import BALANCE_MODES
from gait_sim_node.sim_params import STABILIZERS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ros2 run gait_optimizer_node optimize",
        description="Optimise the HOAP-2's stable gait toward the human reference through the "
                    "/optimize_gait action of a running graph.")
    p.add_argument("--method", default=DEFAULT_METHOD, choices=METHODS, help="optimiser (default: %(default)s)")
    p.add_argument("--delta-alpha", type=float, default=0.0,
                   help="initial change rate per joint group, (0, 1]; 0 = the paper's value for the method")
    p.add_argument("--candidates", type=int, default=0, help="D, candidates per iteration (HC, PG, CMA-ES); 0 = default")
    p.add_argument("--step-size", type=float, default=0.0, help=f"eta, policy-gradient step; 0 = default ({method_defaults('policy_gradient')[2]:g})")
    p.add_argument("--max-iterations", type=int, default=0, help="iteration budget; 0 = default")
    p.add_argument("--seed", type=int, default=0, help="random seed of the optimiser and the simulation noise")
    p.add_argument("--workers", type=int, default=0,
                   help="use at most this many sim workers of the graph in parallel; 0 = all the graph has")
    p.add_argument("--repetitions", type=int, default=0, help=f"runs per stability evaluation; 0 = default ({DEFAULT_REPETITIONS})")
    p.add_argument("--balance", default="", choices=("", *BALANCE_MODES),
                   help=f"none = Eq. 3 as published, com = Eq. 3 + balance filter; default: the server's ({DEFAULT_BALANCE})")
    p.add_argument("--stabilizer", default="", choices=("", *STABILIZERS),
                   help="none = open-loop trials as in the paper, ankle = IMU ankle stabiliser; default: the server's "
                        f"({DEFAULT_STABILIZER})")
    p.add_argument("--confirmations", type=int, default=0,
                   help="further fresh-noise evaluations a stable candidate must pass before it is accepted; "
                        f"0 = the server's default ({DEFAULT_CONFIRMATIONS}), -1 = none (the paper)")
    p.add_argument("--run-name", default="", help="bag folder name under bags/ (default: generated)")
    p.add_argument("--server-timeout", type=float, default=30.0, help="seconds to wait for /optimize_gait")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv if argv is not None else _strip_ros_args(sys.argv[1:]))
    try:
        from gait_optimizer_node.optimize_run import run_client  # rclpy only after --help is handled
        return run_client(args)
    except KeyboardInterrupt:   # Ctrl-C before run_client installed its handlers
        print("optimize: interrupted", file=sys.stderr)
        return 130


def _strip_ros_args(argv):
    if "--ros-args" in argv:
        return argv[:argv.index("--ros-args")]
    return argv


if __name__ == "__main__":
    sys.exit(main())
