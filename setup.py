import compileall
import os
from glob import glob
import subprocess
import sys

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

PACKAGE = 'vehicle_longdyn'
AOT_TIMEOUT_S = 3600


class BuildPyWithKernel(build_py):
    """build_py, the package's bytecode, then the kernel's ahead-of-time compiled entries into
    the built package (vehicle_longdyn/physics/aot_build.py; skipped when up to date or
    VEHICLE_LONGDYN_AOT=0).

    A failure (no C compiler, no numba) is one line and not an error: without the module the
    package compiles with numba's JIT on first use, as it always did.
    """

    def run(self):
        super().run()
        # the bytecode, as install_lib writes it by default, also where PYTHONDONTWRITEBYTECODE
        # turned that off: without it every process compiles the package's sources again
        compileall.compile_dir(os.path.join(self.build_lib, PACKAGE), quiet=1)
        if os.environ.get('VEHICLE_LONGDYN_AOT', '1') == '0':
            print('aot_build: skipped (VEHICLE_LONGDYN_AOT=0)')
            return
        build_lib = os.path.abspath(self.build_lib)
        path = [build_lib] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(path), VEHICLE_LONGDYN_AOT='0')
        command = [sys.executable, '-m', f'{PACKAGE}.physics.aot_build',
                   os.path.join(build_lib, PACKAGE, 'physics')]
        try:
            subprocess.run(command, env=env, timeout=AOT_TIMEOUT_S, check=False)
        except (OSError, subprocess.SubprocessError) as exc:
            print(f'aot_build: not built ({type(exc).__name__}: {exc}); the kernel will be '
                  'compiled by numba on first use')


def share(subdir, pattern):
    return (os.path.join('share', PACKAGE, subdir), sorted(glob(os.path.join(subdir, pattern))))


setup(
    name=PACKAGE,
    cmdclass={'build_py': BuildPyWithKernel},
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
