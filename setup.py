import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'vehicle_longdyn'


def share(subdir, pattern):
    return (os.path.join('share', PACKAGE, subdir), sorted(glob(os.path.join(subdir, pattern))))


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'benchmarks']),
    package_data={PACKAGE: ['data/cycles/*.csv', 'data/cycles/*.md', 'data/pedal_cycles/*/*',
                            'data/samples/*.csv']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        share('config', '*.yaml'),
        share('config/studies', '*.yaml'),
        share('launch', '*.launch.py'),
        share('layouts', '*.json'),
        share('layouts', '*.xml'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vehicle_longdyn maintainers',
    maintainer_email='maintainers@vehicle-longdyn.invalid',
    description='Vehicle longitudinal dynamics simulator for ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim = vehicle_longdyn.nodes.sim:main',
            'play = vehicle_longdyn.nodes.play:main',
            'coastdown = vehicle_longdyn.nodes.coastdown:main',
            'cruise = vehicle_longdyn.nodes.cruise:main',
            'replay = vehicle_longdyn.cli.replay:main',
            'cycle = vehicle_longdyn.cli.cycle:main',
            'performance = vehicle_longdyn.cli.performance:main',
            'coastdown_fit = vehicle_longdyn.cli.coastdown_fit:main',
            'sweep = vehicle_longdyn.cli.sweep:main',
            'bag_repair = vehicle_longdyn.cli.bag_repair:main',
        ],
    },
)
