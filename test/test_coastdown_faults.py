"""Faults during a coast-down recording (issue 14 item 5), on the installed executables.

Each test starts ``sim`` (publish_clock, fast) and ``coastdown`` as in
test_coastdown_node_process.py, in its own ROS domain, and breaks something:

* **a full disk**: ``coastdown`` runs under ``prlimit --fsize`` (a file-size limit, what a full
  disk looks like to a writer, without mount rights): it ends with exit status 1 and one error
  line naming ``bag_repair``, no traceback; ``bag_repair --output`` (on a disk with room)
  rebuilds a bag that passes every check of test/bag_checks.py with every speed sample up to
  the fault on the tick grid;
* **the bag directory removed** mid-run: the writer creates it again from its open file and
  goes on (one warning); the bag is complete, every speed sample on the grid;
* **the bag directory made read-only** mid-run (as a user without CAP_DAC_OVERRIDE: ``setpriv``
  drops it when the tests run as root): the MCAP file is finished, metadata.yaml cannot be
  written: exit 1, one error line naming ``bag_repair``, which rebuilds it; an output in a
  read-only directory at the start is exit 2 with one line;
* **SIGINT / SIGTERM at random moments** of a coast-down (test/coastdown_signals.py; 50 trials
  in ``make soak``): exit 0, the bag passes every check, the run in progress marked partial.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import stat
import subprocess
import time

from mcap.reader import make_reader
import numpy as np

from bag_checks import check_bag, mcap_path
from conftest import installed_executable, START_TIMEOUT_S
from coastdown_signals import interrupt_trial, sim_reset
from test_coastdown_node_process import (coastdown_args, fast_sim_params, NS, SEDAN, TICK_NS,
                                         wait_exit)
from vehicle_longdyn.io.bags import read_bag, read_metadata

# What a user without the root override gets (the tests may run as root in a container).
UNPRIVILEGED = (['setpriv', '--bounding-set=-dac_override,-dac_read_search,-fowner', '--']
                if os.geteuid() == 0 else [])
FSIZE_LIMIT = 200_000           # bytes: the bag's file reaches it a few seconds into the test


def start_sim(launch_exe, params_file):
    return launch_exe('sim', params_files=[SEDAN, fast_sim_params(params_file)],
                      ros_args=['-r', f'__ns:={NS}'])


def repair(bag, out):
    return subprocess.run([installed_executable('bag_repair'), str(bag), '--output', str(out)],
                          capture_output=True, text=True, timeout=300)


def error_lines(text):
    return [line for line in text.splitlines() if '[ERROR]' in line or 'error:' in line]


def speed_on_grid(bag):
    times = read_bag(bag, [f'{NS}/speed'])[f'{NS}/speed'].times_ns
    assert times.size > 10
    assert np.all(np.diff(times) == TICK_NS), 'a speed sample lost or doubled'
    return times


def wait_for_run_start(cd):
    """Bounded wait until the node logs the start of run 1 (the coast is in progress)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while 'run 1 (+): start' not in cd.output():
        assert cd.running(), cd.output()
        assert time.monotonic() < deadline, cd.output()
        time.sleep(0.05)


def test_full_disk_is_one_line_exit_1_and_the_bag_is_repairable(launch_exe, params_file,
                                                                tmp_path):
    sim = start_sim(launch_exe, params_file)
    bag = tmp_path / 'cd'
    cd = launch_exe('coastdown', prefix=['prlimit', f'--fsize={FSIZE_LIMIT}', '--'],
                    ros_args=coastdown_args(bag, runs=2, start_speed=25.0, end_speed=15.0,
                                            recover_speed=14.0))
    assert wait_exit(cd) == 1, cd.output()
    out = cd.output()
    assert 'Traceback' not in out, out
    (line,) = error_lines(out)
    assert 'recording stopped' in line and 'bag_repair' in line and 'File too large' in line
    assert sim.running()
    assert os.path.getsize(mcap_path(str(bag))) <= FSIZE_LIMIT
    fixed = repair(bag, tmp_path / 'fixed')
    assert fixed.returncode == 0, fixed.stderr
    counts = check_bag(str(tmp_path / 'fixed'))
    assert counts[f'{NS}/speed'] > 10
    speed_on_grid(tmp_path / 'fixed')


def test_bag_removed_mid_run_is_created_again_and_complete(launch_exe, params_file,
                                                           tmp_path):
    start_sim(launch_exe, params_file)
    bag = tmp_path / 'cd'
    cd = launch_exe('coastdown', ros_args=coastdown_args(
        bag, runs=1, start_speed=25.0, end_speed=15.0, recover_speed=14.0))
    wait_for_run_start(cd)
    shutil.rmtree(bag)
    assert wait_exit(cd) == 0, cd.output()
    out = cd.output()
    assert out.count('was removed while recording: created again') == 1, out
    assert 'Traceback' not in out and not error_lines(out)
    check_bag(str(bag))
    meta = read_metadata(bag, f'{NS}/coastdown/metadata')
    assert meta['complete'] and [r['status'] for r in meta['runs']] == ['complete']
    times = speed_on_grid(bag)
    (run,) = meta['runs']
    assert times[0] < run['start_ns'] and times[-1] >= run['end_ns']


def test_read_only_output_at_start_is_exit_2_with_one_line(launch_exe, tmp_path):
    parent = tmp_path / 'ro'
    parent.mkdir()
    parent.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    cd = launch_exe('coastdown', prefix=UNPRIVILEGED, ros_args=coastdown_args(
        parent / 'cd', runs=1, sim_node="''"))
    assert cd.wait(START_TIMEOUT_S) == 2, cd.output()
    lines = [ln for ln in cd.output().splitlines() if ln.strip()]
    assert len(lines) == 1 and 'Permission denied' in lines[0] and 'output' in lines[0], lines


def test_bag_made_read_only_mid_run_is_exit_1_and_repairable(launch_exe, params_file,
                                                             tmp_path):
    start_sim(launch_exe, params_file)
    bag = tmp_path / 'cd'
    cd = launch_exe('coastdown', prefix=UNPRIVILEGED, ros_args=coastdown_args(
        bag, runs=1, start_speed=25.0, end_speed=15.0, recover_speed=14.0))
    wait_for_run_start(cd)
    bag.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        assert wait_exit(cd) == 1, cd.output()
    finally:
        bag.chmod(stat.S_IRWXU)
    out = cd.output()
    assert 'Traceback' not in out, out
    (line,) = error_lines(out)
    assert 'Permission denied' in line and 'bag_repair' in line
    assert not (bag / 'metadata.yaml').exists()
    with open(mcap_path(str(bag)), 'rb') as stream:     # the MCAP file itself is finished
        summary = make_reader(stream, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    fixed = repair(bag, tmp_path / 'fixed')
    assert fixed.returncode == 0, fixed.stderr
    counts = check_bag(str(tmp_path / 'fixed'))
    assert sum(counts.values()) == summary.statistics.message_count
    meta = read_metadata(tmp_path / 'fixed', f'{NS}/coastdown/metadata')
    assert meta['complete'] and meta['ended_by'] == 'done'
    speed_on_grid(tmp_path / 'fixed')


def test_signals_at_random_moments_leave_a_valid_bag(ros, launch_exe, params_file, tmp_path):
    start_sim(launch_exe, params_file)
    rng = random.Random(14)
    outcomes = []
    for trial in range(3):
        outcomes.append(interrupt_trial(launch_exe, tmp_path / f'cd{trial}', rng,
                                        max_delay_s=12.0, reset=sim_reset(ros)))
    print('signal trials: ' + json.dumps(outcomes))
    assert len(outcomes) == 3 and all(o['valid'] for o in outcomes)
