"""Install the project's minimal ``ros2`` (tools/ros2_shim.py) as ``<venv>/bin/ros2``.

Skipped when a real ros2cli is present (importable ``ros2cli`` or an ``/opt/ros/*/bin/ros2``),
so that with ROS 2 from apt the real command is always the one used.

Usage: python install_ros2_shim.py VENV_PREFIX
"""
import glob
import importlib.util
import os
import pathlib
import shutil
import sys


def main() -> int:
    venv = pathlib.Path(sys.argv[1])
    target = venv / "bin" / "ros2"
    if importlib.util.find_spec("ros2cli") or glob.glob("/opt/ros/*/bin/ros2"):
        if target.exists() and "ros2_shim" in target.read_text(errors="ignore"):
            target.unlink()
        print("real ros2cli present: no shim installed")
        return 0
    shim = pathlib.Path(__file__).with_name("ros2_shim.py")
    shutil.copyfile(shim, venv / "bin" / "ros2_shim.py")
    target.write_text(f"#!{venv / 'bin' / 'python'}\n"
                      "# ros2_shim: the project's minimal ros2 (tools/ros2_shim.py)\n"
                      "import os, sys\n"
                      "sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))\n"
                      "from ros2_shim import main\n"
                      "sys.exit(main())\n")
    os.chmod(target, 0o755)
    print(f"installed {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
