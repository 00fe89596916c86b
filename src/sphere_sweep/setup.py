"""Package setup for sphere_sweep (ament_python; also installable with pip)."""

from setuptools import find_packages, setup

PACKAGE = 'sphere_sweep'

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
    description=('Robustness studies: thousands of generated scenarios through the planner, '
                 'on Dask, with Parquet results and a report.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sphere_sweep = sphere_sweep.cli:main',
        ],
    },
)
