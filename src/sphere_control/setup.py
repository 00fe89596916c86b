"""Package setup for sphere_control (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

PACKAGE = 'sphere_control'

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
        'Planner for the Chaplygin sphere with three rotors: '
        'control law (4.7), spin in place (4.6), rest-to-rest maneuvers and the motor model.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sphere_planner = sphere_control.planner_node:main',
            'sphere_plan = sphere_control.cli.plan:main',
            'sphere_goal = sphere_control.goal_node:main',
        ],
    },
)
