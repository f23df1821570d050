"""The first start after a fresh build runs every tick on time: the kernel warms up first.

A fresh build is an empty numba cache (``NUMBA_CACHE_DIR`` in a new directory). With the
ahead-of-time compiled entries installed (``colcon build`` builds them when it has a C
compiler; physics/precompiled.py), the sim's tick is one of them: nothing is compiled, numba
is not imported and the cache stays empty. Without them (``VEHICLE_LONGDYN_AOT=0``) the sim
has to compile the kernel; it does so before its timers start and logs how long it took.
Either way the ticks on the clock then come one period apart from the first one, with no
backlog or catch-up warning. How long the first start took is printed, not asserted.
"""

from __future__ import annotations

import os
import re
import shutil
import sysconfig
import time

from nav_msgs.msg import Odometry
import pytest

from conftest import config_path, installed_executable, WARM_UP_TIMEOUT_S

PERIOD_NS = 10_000_000      # sedan: 100 Hz outputs
AOT_LINE = 'the ahead-of-time compiled kernel, numba not imported'


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def installed_aot_module() -> bool:
    """True if the installed package has its ahead-of-time compiled module."""
    lib = os.path.dirname(os.path.dirname(os.path.dirname(installed_executable('sim'))))
    suffix = sysconfig.get_config_var('EXT_SUFFIX')
    return any(os.path.isfile(os.path.join(root, '_aot_kernel' + suffix))
               for root, _, _ in os.walk(lib) if root.endswith(os.path.join(
                   'vehicle_longdyn', 'physics')))


@pytest.mark.parametrize('aot', ['1', '0'], ids=['ahead-of-time', 'jit'])
def test_cold_start_compiles_before_the_timers_and_runs_every_tick(ros, launch_exe, tmp_path,
                                                                   aot):
    if aot == '1' and not installed_aot_module():
        compiler = (sysconfig.get_config_var('CC') or 'cc').split()[0]
        assert shutil.which(compiler) is None, \
            'a C compiler is here but colcon build installed no _aot_kernel module'
        pytest.skip(f'no C compiler ({compiler}): the package was built without the module')
    cache = tmp_path / 'numba_cache'
    cache.mkdir()
    odom = ros.record(Odometry, '/odom', 1000)
    start = time.monotonic()
    proc = launch_exe('sim', params_files=[config_path('sedan.yaml')],
                      env={'NUMBA_CACHE_DIR': str(cache), 'VEHICLE_LONGDYN_AOT': aot})
    # a bounded wait for the compile (75-140 s on a loaded 2-core machine), then 150 ticks
    assert ros.spin_until(lambda: len(odom.messages) >= 150 or not proc.running(),
                          WARM_UP_TIMEOUT_S), proc.output()
    first_s = time.monotonic() - start
    proc.interrupt()
    log = proc.output()
    match = re.search(r'warm-up: the physics kernel is ready after (\d+\.\d+) s \(([^)]*)\)',
                      log)
    assert match, log
    print(f'VEHICLE_LONGDYN_AOT={aot}: warm-up {match.group(1)} s ({match.group(2)}); 150 '
          f'ticks heard {first_s:.1f} s after the start (load {os.getloadavg()[0]:.1f})')
    filled = any(files for _, _, files in os.walk(cache))
    if aot == '1':
        assert match.group(2) == AOT_LINE, log
        assert not filled, 'the ahead-of-time kernel compiles nothing'
    else:
        assert match.group(2) != AOT_LINE, log
        assert filled, 'a fresh compile fills the cache'
    assert log.index('warm-up:') < log.index('paced by the node clock'), log
    assert 'behind its clock' not in log and 'ticks due at once' not in log, log
    stamps = [stamp_ns(m) for m in odom.messages]
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert set(steps) == {PERIOD_NS}, 'every tick once, one period apart, from the first'
