"""The first start after a fresh build runs every tick on time: the kernel warms up first.

A fresh build is an empty numba cache (``NUMBA_CACHE_DIR`` in a new directory): the sim has
to compile the kernel. It does so before its timers start and logs how long it took; the
ticks on the clock then come one period apart from the first one, with no backlog or
catch-up warning.
"""

from __future__ import annotations

import os
import re

from nav_msgs.msg import Odometry

from conftest import config_path, WARM_UP_TIMEOUT_S

PERIOD_NS = 10_000_000      # sedan: 100 Hz outputs


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_cold_start_compiles_before_the_timers_and_runs_every_tick(ros, launch_exe, tmp_path):
    cache = tmp_path / 'numba_cache'
    cache.mkdir()
    odom = ros.record(Odometry, '/odom', 1000)
    proc = launch_exe('sim', params_files=[config_path('sedan.yaml')],
                      env={'NUMBA_CACHE_DIR': str(cache)})
    # a bounded wait for the compile (75-140 s on a loaded 2-core machine), then 150 ticks
    assert ros.spin_until(lambda: len(odom.messages) >= 150 or not proc.running(),
                          WARM_UP_TIMEOUT_S), proc.output()
    proc.interrupt()
    log = proc.output()
    assert any(files for _, _, files in os.walk(cache)), 'a fresh compile fills the cache'
    match = re.search(r'warm-up: the physics kernel is ready after (\d+\.\d+) s', log)
    assert match, log
    assert log.index('warm-up:') < log.index('paced by the node clock'), log
    assert 'behind its clock' not in log and 'ticks due at once' not in log, log
    stamps = [stamp_ns(m) for m in odom.messages]
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert set(steps) == {PERIOD_NS}, 'every tick once, one period apart, from the first'
