"""A minimal ``ros2`` command for machines without ros2cli (PyPI-only ROS 2 Jazzy).

Implements ``ros2 run [--prefix PREFIX] <package> <executable> [args ...]`` the way ros2run
does: the package prefix comes from the ament index of the sourced workspace
(``AMENT_PREFIX_PATH``), the executable is ``<prefix>/lib/<package>/<executable>``, and every
remaining argument (``--ros-args ...`` included) is passed through unchanged. Python scripts
are run with this interpreter, everything else is executed directly. The exit code is the
executable's. Any other verb gets a clear message: a real ROS 2 install provides it.
"""
import os
import shlex
import signal
import subprocess
import sys

USAGE = """usage: ros2 run [--prefix PREFIX] <package> <executable> [args ...]
       ros2 pkg executables [package]

This is the project's minimal ros2 (no ros2cli on this machine); only `run` and
`pkg executables` are implemented. Bags: `ros2 run gait_optimizer_node bag_info BAG` and
`ros2 run gait_optimizer_node replay BAG`."""


def _package_prefix(package: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return get_package_prefix(package)
    except PackageNotFoundError:
        raise SystemExit(f"Package '{package}' not found (is the workspace sourced? `. ./env.sh`)")


def _executables(package: str) -> list:
    libdir = os.path.join(_package_prefix(package), "lib", package)
    if not os.path.isdir(libdir):
        return []
    return sorted(f for f in os.listdir(libdir)
                  if os.path.isfile(os.path.join(libdir, f)) and os.access(os.path.join(libdir, f), os.X_OK))


def _run(argv: list) -> int:
    prefix = None
    if argv and argv[0] == "--prefix":
        if len(argv) < 2:
            raise SystemExit("ros2 run: --prefix needs a value")
        prefix, argv = argv[1], argv[2:]
    elif argv and argv[0].startswith("--prefix="):
        prefix, argv = argv[0].split("=", 1)[1], argv[1:]
    if len(argv) < 2 or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    package, executable, args = argv[0], argv[1], argv[2:]
    path = os.path.join(_package_prefix(package), "lib", package, executable)
    if not os.path.isfile(path):
        raise SystemExit(f"No executable found: '{executable}' in package '{package}' "
                         f"(has: {', '.join(_executables(package)) or 'none'})")
    cmd = [path] + args
    with open(path, "rb") as f:
        first = f.readline()
    if path.endswith(".py") or (first.startswith(b"#!") and b"python" in first):
        cmd = [sys.executable, path] + args
    if prefix:
        cmd = shlex.split(prefix) + cmd
    # Like ros2run: the child owns Ctrl-C. A terminal's SIGINT reaches the whole process group;
    # a SIGINT/SIGTERM sent to this process alone (a launcher, `kill`) is forwarded, and we
    # wait for the child to finish its clean shutdown instead of killing it.
    proc = subprocess.Popen(cmd)

    def forward(signum, _frame):
        if proc.poll() is None:
            proc.send_signal(signum)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    return proc.wait()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if argv else 2
    verb, rest = argv[0], argv[1:]
    if verb == "run":
        return _run(rest)
    if verb == "pkg" and rest[:1] == ["executables"]:
        from ament_index_python.packages import get_packages_with_prefixes
        pkgs = rest[1:] or sorted(get_packages_with_prefixes())
        for pkg in pkgs:
            for exe in _executables(pkg):
                print(f"{pkg} {exe}")
        return 0
    print(f"ros2: the verb '{' '.join(argv[:2])}' is not implemented here: this machine has no "
          f"ros2cli (not on PyPI). Only `ros2 run` and `ros2 pkg executables` are provided; "
          f"install ROS 2 Jazzy from apt for the full CLI.", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
