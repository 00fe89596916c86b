"""Package setup for sphere_log (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

PACKAGE = 'sphere_log'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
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
