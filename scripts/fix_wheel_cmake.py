"""Rewrite the build host's paths baked into the ROS 2 wheels' CMake export files.

The PyPI wheels were built under /opt/python/cp311-cp311; their exported targets list that
interpreter's include directory and NumPy's, which do not exist here, and CMake refuses
imported targets whose include paths are missing (TOOLCHAIN.md, step 2). This script points them
at this interpreter's include dir and ``numpy.get_include()``. It is idempotent: a second run
finds nothing to rewrite.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_HOST_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_HOST_NUMPY_INCLUDE = (
    "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
)


def main() -> int:
    prefix = Path(sys.prefix)
    share = prefix / "share"
    if not share.is_dir():
        print(
            f"fix_wheel_cmake: {share} does not exist: are the ROS wheels installed?",
            file=sys.stderr,
        )
        return 1
    replacements = {
        BUILD_HOST_NUMPY_INCLUDE: numpy.get_include(),
        BUILD_HOST_PYTHON_INCLUDE: sysconfig.get_paths()["include"],
    }
    for target in replacements.values():
        if not Path(target).is_dir():
            print(
                f"fix_wheel_cmake: include dir {target} is missing (install python3-dev?)",
                file=sys.stderr,
            )
            return 1
    changed = 0
    for path in share.rglob("*.cmake"):
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new, encoding="utf-8", errors="surrogateescape")
            changed += 1
    print(f"fix_wheel_cmake: rewrote {changed} CMake file(s) under {share}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
