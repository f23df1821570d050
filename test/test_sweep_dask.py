"""Studies on Dask (issue 15 checks): embedded cluster, a killed worker, an external scheduler.

The study: a 3 x 2 grid (mass x final drive) on the sedan plus one deliberately invalid point
(``initial.gear`` 6 on a 5-speed gearbox), tasks ``performance`` and ``drive_cycle`` on UDDS.
The oracle is the serial run (``--scheduler none``) of the same file: every other run must
give the same table, bit for bit, except the ``worker`` column. The driver runs at 100 Hz
physics (``set``) and 5 Hz control to keep the suite short; they are not what is tested here.
Everything listens on 127.0.0.1 only, and every process a test starts is stopped.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest
import yaml

from vehicle_longdyn.sweeps.runner import sweep

from conftest import installed_executable

MASSES = [1200.0, 1500.0, 1800.0]
FINAL_DRIVES = [3.6, 4.1]
STUDY = {
    'base': 'sedan',
    'set': {'physics_rate_hz': 100.0, 'rate_hz': 100.0},
    'factors': {'vehicle.mass': MASSES, 'gearbox.final_drive': FINAL_DRIVES},
    'points': [{'vehicle.mass': 1500.0, 'initial.gear': 6}],
    'tasks': {'performance': {}, 'drive_cycle': {'cycles': ['udds'], 'control_rate_hz': 5.0}},
}
N_POINTS = len(MASSES) * len(FINAL_DRIVES) + 1
N_ROWS = 2 * N_POINTS
START_TIMEOUT_S = 120.0


@pytest.fixture(scope='module')
def study_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('study') / 'grid.yaml'
    path.write_text(yaml.safe_dump(STUDY, sort_keys=False))
    return str(path)


@pytest.fixture(scope='module')
def serial(study_file, tmp_path_factory):
    out = str(tmp_path_factory.mktemp('serial'))
    return sweep(study_file, out, scheduler='none', progress=False, plots=False)


def same_table(table, reference) -> None:
    assert table.num_rows == N_ROWS
    keys = list(zip(table.column('point_id').to_pylist(), table.column('task').to_pylist()))
    assert len(set(keys)) == N_ROWS                          # nothing lost, nothing twice
    assert table.drop_columns(['worker']).equals(reference.drop_columns(['worker']))


def test_serial_reference_is_physical(serial):
    rows = serial.to_pylist()
    perf = {(r['vehicle.mass'], r['gearbox.final_drive']): r['time_0_100_s'] for r in rows
            if r['task'] == 'performance' and not r['error']}
    for fd in FINAL_DRIVES:          # heavier is slower (3.126: a = F / m_eq)
        times = [perf[(m, fd)] for m in MASSES]
        assert times[0] < times[1] < times[2], (fd, times)
    energy = {(r['vehicle.mass'], r['gearbox.final_drive']): r['source_energy_j'] for r in rows
              if r['task'] == 'drive_cycle:udds' and not r['error']}
    for fd in FINAL_DRIVES:          # and needs more energy on the same cycle
        assert energy[(1200.0, fd)] < energy[(1500.0, fd)] < energy[(1800.0, fd)]
    bad = [r for r in rows if r['point_id'] == N_POINTS - 1]
    assert len(bad) == 2 and all('initial.gear = 6 is invalid' in r['error'] for r in bad)
    assert all(r['time_0_100_s'] is None and r['source_energy_j'] is None for r in bad)
    assert all(r['config_sha256'] and r['package_version'] for r in rows)


def test_embedded_cluster_of_two_workers_gives_the_serial_table(study_file, serial, tmp_path):
    table = sweep(study_file, str(tmp_path / 'out'), scheduler='local', workers=2,
                  progress=False, plots=False)
    same_table(table, serial)
    pids = {w.rsplit(':', 1)[1] for w in table.column('worker').to_pylist()}
    assert len(pids) >= 2 and str(os.getpid()) not in pids


@pytest.fixture(scope='module')
def client():
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address='127.0.0.1:0', host='127.0.0.1') as cluster, \
            Client(cluster) as dask_client:
        yield dask_client


def test_points_are_grouped_into_tasks_of_about_the_aimed_work(client, tmp_path):
    """Performance points take well under a second: once their time is measured they go in
    groups (the callback sees each finished task's points at once)."""
    spec = {'base': 'sedan', 'tasks': {'performance': {}},
            'factors': {'vehicle.mass': [1100.0, 1400.0, 1700.0, 2000.0],
                        'gearbox.final_drive': [3.5, 4.0, 4.5]}}
    steps = []
    table = sweep(spec, str(tmp_path / 'out'), scheduler=client, progress=False, plots=False,
                  chunk_seconds=3.0, callback=lambda done, total, failed: steps.append(done))
    sizes = [b - a for a, b in zip([0] + steps, steps)]
    assert sum(sizes) == table.num_rows == 12
    assert sizes[0] == 1                      # nothing measured yet: one point
    assert max(sizes) >= 2 and len(sizes) < 12, sizes


def test_killed_worker_loses_and_duplicates_nothing(client, study_file, serial, tmp_path):
    killed = []

    def kill_one(done, total, failed):
        if not killed and done >= 1:
            busy = client.processing()          # worker address -> its task keys
            target = max(busy, key=lambda a: len(busy[a]))
            pid = client.run(os.getpid, workers=[target])[target]
            os.kill(pid, signal.SIGKILL)
            killed.append((pid, len(busy[target]), done))
    table = sweep(study_file, str(tmp_path / 'out'), scheduler=client, progress=False,
                  plots=False, callback=kill_one)
    assert killed and killed[0][1] >= 1                # it was running a point
    same_table(table, serial)
    errors = [e for e in table.column('error').to_pylist() if e]
    assert len(errors) == 2                            # only the invalid point
    # The killed worker's results are only those gathered before the kill (the first finished
    # task may well have been its own); every point it was running was recomputed elsewhere.
    pid, _, done_at_kill = killed[0]
    by_killed = {r['point_id'] for r in table.to_pylist()
                 if r['worker'].rsplit(':', 1)[1] == str(pid)}
    assert len(by_killed) <= done_at_kill, (by_killed, done_at_kill)


def _wait_for(predicate, what, timeout_s=START_TIMEOUT_S):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.2)
    raise AssertionError(f'timed out waiting for {what}')


def test_external_scheduler_and_worker_on_localhost(study_file, serial, tmp_path):
    dask = os.path.join(os.path.dirname(sys.executable), 'dask')   # the venv's, as a user has
    sched_file = str(tmp_path / 'scheduler.json')
    logs = [open(tmp_path / name, 'w') for name in ('scheduler.log', 'worker.log')]
    procs = [subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port', '0',
                               '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
                               '--scheduler-file', sched_file],
                              stdout=logs[0], stderr=subprocess.STDOUT)]
    try:
        _wait_for(lambda: os.path.exists(sched_file) and os.path.getsize(sched_file) > 0,
                  'the scheduler file')
        with open(sched_file, encoding='utf-8') as stream:
            address = json.load(stream)['address']
        assert address.startswith('tcp://127.0.0.1:')
        procs.append(subprocess.Popen(
            [dask, 'worker', address, '--nthreads', '1', '--no-nanny', '--host', '127.0.0.1',
             '--no-dashboard'],
            stdout=logs[1], stderr=subprocess.STDOUT))
        out = str(tmp_path / 'out')
        res = subprocess.run([installed_executable('sweep'), study_file, '--output', out,
                              '--scheduler', address, '--quiet', '--no-plots'],
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        assert 'rows from 1 worker processes' in res.stdout
        same_table(pq.read_table(os.path.join(out, 'results.parquet')), serial)
        # the same cluster named by its scheduler file (what dask-jobqueue deployments share)
        out = str(tmp_path / 'out_file')
        res = subprocess.run([installed_executable('sweep'), study_file, '--output', out,
                              '--scheduler', sched_file, '--quiet', '--no-plots'],
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        same_table(pq.read_table(os.path.join(out, 'results.parquet')), serial)
        # a scheduler file that names nobody listening is one line and exit 2
        dead = tmp_path / 'dead.json'
        dead.write_text(json.dumps({'type': 'Scheduler', 'address': 'tcp://127.0.0.1:9',
                                    'id': 'Scheduler-gone', 'services': {}, 'workers': {}}))
        res = subprocess.run([installed_executable('sweep'), study_file, '--output',
                              str(tmp_path / 'out_dead'), '--scheduler', str(dead), '--quiet',
                              '--no-plots'], capture_output=True, text=True, timeout=600)
        assert res.returncode == 2 and str(dead) in res.stderr, res.stderr
        assert res.stderr.strip().count('\n') == 0, res.stderr
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGINT)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for log in logs:
            log.close()
