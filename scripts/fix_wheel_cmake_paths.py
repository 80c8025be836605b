"""Point the ROS 2 wheels' CMake files at this interpreter's include directories.

The ros-* wheels are built in a manylinux image whose Python lives in /opt/python/cp311-cp311;
their generated CMake config files name that path for Python's and numpy's headers, and the
rosidl Python generator then fails to find them. Rewrite them in place (idempotent).
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILDER_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILDER_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main(venv: str) -> int:
    replacements = {
        BUILDER_NUMPY_INCLUDE: numpy.get_include(),
        BUILDER_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in Path(venv, "share").rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed += 1
    print(f"fix_wheel_cmake_paths: rewrote {changed} CMake files under {venv}/share")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: fix_wheel_cmake_paths.py VENV")
    sys.exit(main(sys.argv[1]))
