"""Package setup for sphere_viz (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

PACKAGE = 'sphere_viz'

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
    description=('Live view: a Foxglove WebSocket bridge that relays every topic raw and draws '
                 'the ball, its plan and its rotors as a 3D scene.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sphere_bridge = sphere_viz.bridge_node:main',
        ],
    },
)
