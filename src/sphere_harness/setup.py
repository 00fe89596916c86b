"""Package setup for sphere_harness (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

PACKAGE = 'sphere_harness'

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
    description=('Scenarios and harnesses shared by the tests, the benchmarks and the demo '
                 'of the sphere stack.'),
    license='Apache-2.0',
)
