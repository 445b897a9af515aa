"""Repair the ROS 2 wheels' exported CMake targets (idempotent).

Some ``<venv>/share/*/cmake/*.cmake`` files of the ros-python-wheels name the wheel builder's
include directories (``/opt/python/cp311-cp311/...``), which do not exist here, and CMake's
generate step then fails for any package that builds interfaces against them. They are
rewritten to this interpreter's include directory and numpy's.

Usage: python repair_wheel_cmake.py VENV_PREFIX
"""
import pathlib
import sys
import sysconfig

import numpy

BUILDER_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILDER_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main() -> int:
    prefix = pathlib.Path(sys.argv[1])
    replacements = {
        BUILDER_NUMPY_INCLUDE: numpy.get_include(),
        BUILDER_PY_INCLUDE: sysconfig.get_paths()["include"],
    }
    repaired = 0
    for path in sorted(prefix.glob("share/*/cmake/*.cmake")):
        text = path.read_text()
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            repaired += 1
    print(f"repaired {repaired} CMake export file(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
