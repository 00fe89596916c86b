"""Package setup for sphere_log (ament_python; also installable with pip)."""

import os
from pathlib import Path
import sys

from setuptools import Extension, find_packages, setup

PACKAGE = 'sphere_log'


def ros_prefixes():
    """Install prefixes that may hold rcl's headers and libraries (a ROS install, a venv)."""
    found = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [p for p in found + [Path(sys.prefix)] if (p / 'include' / 'rcl').is_dir()]


def raw_io_extension():
    """sphere_log._rawio (batch take/publish through rcl), built where rcl's headers are.

    Optional: without it the recorder takes messages through rclpy.
    """
    prefixes = ros_prefixes()
    include = [str(d) for p in prefixes for d in sorted((p / 'include').iterdir()) if d.is_dir()]
    libs = [str(p / 'lib') for p in prefixes]
    return Extension('sphere_log._rawio', sources=['sphere_log/_rawio.c'],
                     include_dirs=include, library_dirs=libs, runtime_library_dirs=libs,
                     libraries=['rcl', 'rmw', 'rcutils'], optional=True)


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    ext_modules=[raw_io_extension()],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='Sphere stack maintainers',
    maintainer_email='maintainers@sphere-stack.invalid',
    description=(
        'Recorder and replay of rosbag2-compatible MCAP bags, and plots of plans, runs and bags.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sphere_recorder = sphere_log.recorder_node:main',
            'sphere_replay = sphere_log.replay_node:main',
            'sphere_plot = sphere_log.cli.plot:main',
        ],
    },
)
