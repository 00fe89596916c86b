"""Build the interface packages into the venv (part of ``make venv``).

``vendor/tf2_msgs`` (the /tf message, which the PyPI wheels lack; on a real install the
system's is used) and ``src/sphere_interfaces``, in that order.

The ROS 2 Jazzy wheels on PyPI carry ament_cmake and the rosidl generators, but their CMake
export files name the include directories of the machine the wheels were built on
(``/opt/python/cp3XX-cp3XX/...``). Those paths are pointed at this Python's headers and
numpy's, then the package is configured, built and installed with CMake into the venv, where
``AMENT_PREFIX_PATH`` finds it like any other ROS package. On a real ROS install, colcon builds
the same package (see ros2_ws/README.md) and this script is not needed.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import subprocess
import sys
import sysconfig

import numpy

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (ROOT / 'vendor' / 'tf2_msgs', ROOT / 'src' / 'sphere_interfaces')
#: build-machine paths in the wheels' CMake files, and what they become here
BUILD_PATHS = (
    (re.compile(r'/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include'),
     numpy.get_include()),
    (re.compile(r'/opt/python/cp3\d+-cp3\d+/include/python3\.\d+'),
     sysconfig.get_paths()['include']),
)


def fix_build_paths(prefix: Path) -> int:
    """Rewrite the build-machine include paths in the CMake files under ``prefix/share``.

    Returns how many files changed (0 the second time).
    """
    changed = 0
    for path in prefix.glob('share/*/cmake/*.cmake'):
        text = path.read_text()
        new = text
        for pattern, here in BUILD_PATHS:
            new = pattern.sub(here, new)
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


def run(cmd: list[str], log: Path, env: dict[str, str]) -> None:
    with log.open('w') as out:
        done = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
    if done.returncode != 0:
        tail = log.read_text().splitlines()[-40:]
        sys.exit(f'build_interfaces: {" ".join(cmd[:3])} ... failed (exit {done.returncode});'
                 f' last lines of {log}:\n' + '\n'.join(tail))


def build(package: Path, prefix: Path) -> None:
    """Configure, build and install one ament_cmake interface package into ``prefix``."""
    out = ROOT / 'build' / package.name
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), CMAKE_PREFIX_PATH=str(prefix))
    run(['cmake', '-S', str(package), '-B', str(out), f'-DCMAKE_INSTALL_PREFIX={prefix}',
         f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF'],
        out / 'configure.log', env)
    run(['cmake', '--build', str(out), '-j', str(os.cpu_count() or 1)], out / 'build.log', env)
    run(['cmake', '--install', str(out)], out / 'install.log', env)
    print(f'build_interfaces: {package.name} installed in {prefix}')


def main() -> int:
    prefix = Path(sys.prefix)
    fix_build_paths(prefix)
    for package in PACKAGES:
        build(package, prefix)
    return 0


if __name__ == '__main__':
    sys.exit(main())
