"""``ros2 run gait_optimizer_node bag_info BAG``: a ``ros2 bag info``-style summary of a bag.

Reads MCAP and sqlite3 bags. A bag whose recording was killed (no ``metadata.yaml``) is
recovered first, like ``ros2 bag reindex`` (see ``recording.recover``), and the command says
how much it kept.
"""
import argparse
import sys

from gait_sim_node.spin import ros2_run_prog


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog=ros2_run_prog("bag_info", "gait_optimizer_node"),
                                description="Summarise a rosbag2 bag, MCAP or sqlite3 (what `ros2 bag info` prints).")
    p.add_argument("bag", help="bag folder (with metadata.yaml), e.g. bags/<run-name>")
    p.add_argument("--no-recover", action="store_true",
                   help="do not recover a bag whose recording was killed (no metadata.yaml); report it instead")
    args = p.parse_args(argv)
    from gait_recorder.recording import summarize
    try:
        summary = summarize(args.bag, recover_killed=not args.no_recover)
    except Exception as exc:  # rosbags raises several error types: report them all the same way
        print(f"bag_info: cannot read bag '{args.bag}': {exc}", file=sys.stderr)
        return 1
    if summary.recovered is not None:
        print(f"bag_info: {summary.recovered.format()}", file=sys.stderr)
    print(summary.format())
    return 0


if __name__ == "__main__":
    sys.exit(main())
