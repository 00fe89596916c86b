"""Package setup for sphere_sim (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

PACKAGE = 'sphere_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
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
        'Simulator of the Chaplygin sphere with three rotors: '
        'full ball-and-rotor dynamics, offline tool and ROS node.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sphere_sim = sphere_sim.sim_node:main',
            'sphere_simulate = sphere_sim.cli.simulate:main',
        ],
    },
)
