"""``ros2 run gait_optimizer_node bag_info BAG``: a ``ros2 bag info``-style summary of a bag."""
import argparse
import sys


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="ros2 run gait_optimizer_node bag_info",
                                description="Summarise a rosbag2 bag (what `ros2 bag info` prints).")
    p.add_argument("bag", help="bag folder (with metadata.yaml), e.g. bags/<run-name>")
    args = p.parse_args(argv)
    from gait_optimizer_node.recording import summarize
    try:
        print(summarize(args.bag).format())
    except Exception as exc:  # rosbags raises several error types: report them all the same way
        print(f"bag_info: cannot read bag '{args.bag}': {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
