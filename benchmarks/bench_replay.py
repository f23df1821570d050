"""``replay`` benchmark (issue 4, item 7): a WLTC-length pedal bag replayed to a bag on
sedan.yaml at 1 kHz physics, 100 Hz output. Prints the real-time factor (end to end, and of
the physics alone) and the bag write throughput (messages/s); the cost of crash-safe bags
(0.5 s chunks synced to the disk against 1 MiB chunks flushed only: time and size); and the
package's writer against one rosbags ``Writer.write`` per message. First the start-up (issue 13:
``replay`` of a 2-row CSV in under 0.5 s wall): a fresh ``replay`` process of the installed
package (its kernel compiled ahead of time, ``physics/precompiled.py``) and one with numba's
JIT (``VEHICLE_LONGDYN_AOT=0``) against a bare ``python`` and ones that only import numpy, or
numpy and numba, alternately (A B C D E ..., median), wall and CPU time, and where the replay's
own start-up goes (``python -X importtime``).

The pedal bag is the shipped WLTC class 3b bag in ``vehicle_longdyn/data/pedal_cycles/`` when
present; otherwise one is generated here with the driver model (or, failing that, a seeded
pseudo-random 1800 s cycle).

Run: python benchmarks/bench_replay.py [--startup-only] [--rounds 7]
(no asserts on time: shared, noisy machines)
"""

import argparse
import contextlib
import io
import os
import pathlib
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vehicle_longdyn.cli import replay as replay_cli  # noqa: E402
from vehicle_longdyn.io import bags  # noqa: E402
from vehicle_longdyn.io.config import load_config, resolve_config_path  # noqa: E402
from vehicle_longdyn.physics.model import constant_inputs, simulate  # noqa: E402
from vehicle_longdyn.physics.records import OUTPUT_COLUMNS, PedalCycle  # noqa: E402

CONFIG = resolve_config_path('sedan.yaml')
PHYSICS_HZ = 1000.0
OUTPUT_HZ = 100.0
SEED = 20261213


def _copy_messages(src, bag):
    """Every message of the bag ``src`` into the open BagWriter ``bag``, in log-time order."""
    types = bags.bag_topics(src)
    data = bags.read_bag(src, raw=list(types))
    for topic, msgtype in types.items():
        bag.add_topic(topic, msgtype)
    merged = sorted((int(t), topic, d) for topic, s in data.items()
                    for t, d in zip(s.times_ns.tolist(), s.values))
    write = bag.write_raw
    for t_ns, topic, raw in merged:
        write(topic, t_ns, raw)


def _chunk_count(bag_dir):
    from vehicle_longdyn.io.bags import index
    mcap = next(pathlib.Path(bag_dir).glob('*.mcap'))
    return len(index.scan(mcap.read_bytes(), verify=False).chunks)


def _rosbags_write(src, dst):
    """Wall time of the messages of ``src`` written through rosbags' Writer, one per call."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    types = bags.bag_topics(src)
    data = bags.read_bag(src, raw=list(types))
    merged = sorted((int(t), topic, d) for topic, s in data.items()
                    for t, d in zip(s.times_ns.tolist(), s.values))
    t0 = time.perf_counter()
    with Writer(dst, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {topic: w.add_connection(topic, msgtype, typestore=bags.typestore())
                 for topic, msgtype in types.items()}
        for t_ns, topic, raw in merged:
            w.write(conns[topic], t_ns, raw)
    return time.perf_counter() - t0


def shipped_pedal_bag():
    base = ROOT / 'vehicle_longdyn' / 'data' / 'pedal_cycles'
    if not base.is_dir():
        return None
    for candidate in sorted(base.iterdir()):
        if 'wltc' in candidate.name and (candidate / 'metadata.yaml').is_file():
            return candidate
    return None


def random_cycle(duration_s=1800.0, hold_s=2.0):
    rng = np.random.default_rng(SEED)
    t = np.arange(0.0, duration_s + hold_s, hold_s)
    n = len(t)
    throttle = np.clip(rng.normal(0.35, 0.3, n), 0.0, 1.0)
    brake = np.where(rng.uniform(size=n) < 0.2, rng.uniform(0.05, 0.6, n), 0.0)
    throttle[brake > 0] = 0.0
    gear = np.minimum(1 + (np.arange(n) // 30) % 5, 5)
    grade = np.clip(np.cumsum(rng.normal(0.0, 0.01, n)), -0.08, 0.08)
    return PedalCycle(time_s=t, throttle=throttle, brake=brake, gear=gear, road_grade=grade)


def generated_pedal_bag(workdir, config):
    path = os.path.join(workdir, 'wltc_class3b_pedals')
    try:
        from vehicle_longdyn.driver import drive_cycle
        from vehicle_longdyn.io.cycles import load_speed_cycle
        t0 = time.perf_counter()
        driven = drive_cycle(config, *load_speed_cycle('wltc_class3b'))
        cycle = driven.pedals
        how = f'generated with the driver model from WLTC class 3b ' \
              f'({time.perf_counter() - t0:.1f} s)'
    except Exception as exc:  # noqa: BLE001 - the benchmark still runs without the driver
        cycle = random_cycle()
        how = f'generated: seeded pseudo-random 1800 s cycle (driver model unavailable: {exc})'
    bags.write_pedal_bag(path, cycle)
    return pathlib.Path(path), how


def _child_run(argv, env, cwd=None):
    """Wall and CPU (user + system) seconds of one child process (in ``cwd``: ``python -m``
    puts it first on the path)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True, cwd=cwd)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f'{argv}: exit {proc.returncode}: {proc.stderr.strip()}')
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _import_costs(argv, env, names, cwd=None):
    """Cumulative import time (s) of each of ``names`` in one ``-X importtime`` run."""
    proc = subprocess.run([sys.executable, '-X', 'importtime'] + argv[1:], env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          cwd=cwd)
    costs = {}
    for line in proc.stderr.splitlines():
        parts = line.split('|')
        if len(parts) == 3 and parts[2].strip() in names and parts[2].strip() not in costs:
            costs[parts[2].strip()] = int(parts[1]) / 1e6
    return costs


def installed_package_dir():
    """The folder holding the installed package (``colcon build``, sourced), or None."""
    try:
        from ament_index_python.packages import get_package_prefix
        prefix = get_package_prefix('vehicle_longdyn')
    except Exception:  # noqa: BLE001 - not installed with ament
        return None
    version = f'python{sys.version_info.major}.{sys.version_info.minor}'
    for sub in ('site-packages', 'dist-packages'):
        path = pathlib.Path(prefix) / 'lib' / version / sub
        if (path / 'vehicle_longdyn').is_dir():
            return path
    return None


def startup(workdir, rounds, package_dir=None):
    """The start-up figure of issue 13: ``replay`` of a 2-row CSV, a fresh process each time,
    as installed (the kernel compiled ahead of time when its module is there) and with
    ``VEHICLE_LONGDYN_AOT=0`` (numba's JIT, its cache warm)."""
    csv = os.path.join(workdir, 'two_rows.csv')
    with open(csv, 'w') as f:
        f.write('time_s,throttle,brake,gear,road_grade\n0.0,0.3,0.0,1,0.0\n1.0,0.3,0.0,1,0.0\n')
    package_dir = pathlib.Path(package_dir or installed_package_dir() or ROOT)
    aot = sorted((package_dir / 'vehicle_longdyn' / 'physics').glob('_aot_kernel*'))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(package_dir)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep)
                              if p]))
    env.pop('VEHICLE_LONGDYN_AOT', None)
    replay = [sys.executable, '-m', 'vehicle_longdyn.cli.replay', '--params', 'sedan',
              '--inputs', csv, '--output', os.path.join(workdir, 'two_rows_out.csv'),
              '--overwrite']
    runs = {
        'python -c pass': ([sys.executable, '-c', 'pass'], env),
        'import numpy': ([sys.executable, '-c', 'import numpy'], env),
        'import numpy, numba': ([sys.executable, '-c', 'import numpy, numba'], env),
        'replay, 2-row CSV': (replay, env),
        'replay, JIT (AOT=0)': (replay, dict(env, VEHICLE_LONGDYN_AOT='0')),
    }
    print(f'start-up: package {package_dir} (ahead-of-time module: '
          f'{aot[0].name if aot else "none, the JIT runs"})')
    for argv, run_env in (runs['replay, 2-row CSV'], runs['replay, JIT (AOT=0)']):
        _child_run(argv, run_env, workdir)        # numba's cache is written if it was not
    walls = {label: [] for label in runs}
    cpus = {label: [] for label in runs}
    for _ in range(rounds):
        for label, (argv, run_env) in runs.items():
            wall, cpu = _child_run(argv, run_env, workdir)
            walls[label].append(wall)
            cpus[label].append(cpu)
    print(f'start-up: a fresh process each, A B C D E A B C D E ..., median of {rounds} (load '
          f'average {", ".join(f"{x:.1f}" for x in os.getloadavg())})')
    for label in runs:
        print(f'  {label:<22} wall {statistics.median(walls[label]):6.3f} s   CPU '
              f'{statistics.median(cpus[label]):6.3f} s   (walls '
              f'{", ".join(f"{w:.2f}" for w in walls[label])})')
    replay_wall = statistics.median(walls['replay, 2-row CSV'])
    print(f'  replay of a 2-row CSV: {replay_wall:.3f} s wall, '
          f'{statistics.median(cpus["replay, 2-row CSV"]):.3f} s CPU (goal < 0.5 s wall: '
          f'{"met" if replay_wall < 0.5 else "not met"}); with the JIT '
          f'{statistics.median(walls["replay, JIT (AOT=0)"]):.3f} s wall; importing numpy '
          f'alone {statistics.median(walls["import numpy"]):.3f} s, numpy + numba '
          f'{statistics.median(walls["import numpy, numba"]):.3f} s')
    names = ('numpy', 'numba', 'vehicle_longdyn.cli.common', 'vehicle_longdyn.io.config',
             'vehicle_longdyn.io.bags', 'vehicle_longdyn.analysis.consumption',
             'scipy.linalg', 'scipy.interpolate',
             'scipy.optimize', 'scipy.stats', 'rosbags')
    costs = _import_costs(replay, env, names, workdir)
    print('  replay imports (python -X importtime, cumulative, one run): '
          + ', '.join(f'{name} {costs[name]:.3f} s' for name in names if name in costs)
          + '; not imported: '
          + ', '.join(name for name in names if name not in costs))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--startup-only', action='store_true', help='only the start-up figure')
    parser.add_argument('--rounds', type=int, default=7, help='start-up rounds (median)')
    parser.add_argument('--package-dir', metavar='DIR',
                        help='the folder holding the vehicle_longdyn package the start-up runs '
                             '(default: the installed one when sourced, else this tree)')
    args = parser.parse_args(argv)
    config = load_config(CONFIG)
    workdir = tempfile.mkdtemp(prefix='bench_replay_')
    try:
        startup(workdir, args.rounds, args.package_dir)
        if args.startup_only:
            return
        pedal_bag = shipped_pedal_bag()
        how = 'shipped'
        if pedal_bag is None:
            pedal_bag, how = generated_pedal_bag(workdir, config)
        cycle = bags.read_pedal_cycle(str(pedal_bag), config=config)
        n_in = sum(len(s.times_ns) for s in bags.read_bag(str(pedal_bag)).values())
        print(f'pedal bag: {pedal_bag} ({how}); {len(cycle.time_s)} samples, {n_in} messages, '
              f'{cycle.duration_s:.0f} s')

        # 1. end to end, as a user runs it (in-process: interpreter start not counted)
        out_bag = os.path.join(workdir, 'replay_out')
        buf = io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(buf):
            code = replay_cli.main(['--params', CONFIG, '--inputs', str(pedal_bag), '--output',
                                    out_bag, '--physics-rate', str(PHYSICS_HZ),
                                    '--output-rate', str(OUTPUT_HZ)])
        wall_cli = time.perf_counter() - t0
        assert code == 0, 'replay failed'
        print('replay says:', buf.getvalue().strip())

        # 2. the parts, timed apart (kernel already loaded)
        t0 = time.perf_counter()
        simulate(config, constant_inputs(0.02), physics_rate_hz=PHYSICS_HZ,
                 output_rate_hz=OUTPUT_HZ)
        t1 = time.perf_counter()
        result = simulate(config, cycle, physics_rate_hz=PHYSICS_HZ, output_rate_hz=OUTPUT_HZ)
        wall_sim = time.perf_counter() - t1
        sim_s = float(result.time_s[-1])
        path = os.path.join(workdir, 'result_bag')
        t2 = time.perf_counter()
        counts = bags.write_result_bag(path, result)
        wall_write = time.perf_counter() - t2
        n_msgs = sum(counts.values())
        size_mb = sum(f.stat().st_size for f in pathlib.Path(path).iterdir()) / 1e6

        # 3. the cost of crash safety: the same bag with 0.5 s chunks synced (the default),
        #    0.5 s chunks flushed only, and 1 MiB chunks flushed only (the layout before)
        modes = {}
        for label, kwargs in (('0.5 s chunks, fsync each', {}),
                              ('0.5 s chunks, flush only', {'fsync': False}),
                              ('1 MiB chunks, flush only', {'fsync': False,
                                                            'chunk_span_s': 1e9})):
            target = os.path.join(workdir, 'mode_' + str(len(modes)))
            t3 = time.perf_counter()
            with bags.BagWriter(target, **kwargs) as bag:
                _copy_messages(path, bag)
            mb = sum(f.stat().st_size for f in pathlib.Path(target).iterdir()) / 1e6
            modes[label] = (time.perf_counter() - t3, mb, _chunk_count(target))

        # 4. rosbags' public Writer.write, one call per message, on the first 20000 samples
        n_cmp = min(len(result), 20000)
        sub = type(result)(**{k: getattr(result, k)[:n_cmp] for k in
                              OUTPUT_COLUMNS + ('front_wheel_speed_rad_per_s',
                                                'rear_wheel_speed_rad_per_s')})
        sub_path = os.path.join(workdir, 'sub_fast')
        t3 = time.perf_counter()
        bags.write_result_bag(sub_path, sub, fsync=False)     # like rosbags: no sync
        wall_fast = time.perf_counter() - t3
        wall_slow = _rosbags_write(sub_path, os.path.join(workdir, 'sub_slow'))

        print(f'simulated {sim_s:.0f} s, {len(result)} output samples at {OUTPUT_HZ:g} Hz, '
              f'{PHYSICS_HZ:g} Hz physics, MF tyre')
        print(f'real-time factor, replay end to end (read + sim + write, kernel load '
              f'included): {sim_s / wall_cli:.0f}x ({wall_cli:.2f} s)')
        print(f'real-time factor, physics only: {sim_s / wall_sim:.0f}x ({wall_sim:.3f} s; '
              f'kernel load {t1 - t0:.3f} s already paid)')
        print(f'bag write: {n_msgs} messages on {len(counts)} topics, {size_mb:.1f} MB in '
              f'{wall_write:.2f} s -> {n_msgs / wall_write:,.0f} messages/s '
              f'({size_mb / wall_write:.1f} MB/s)')
        base = modes['1 MiB chunks, flush only']
        for label, (wall, mb, n_chunks) in modes.items():
            print(f'bag write, {label}: {wall:.2f} s ({n_msgs / wall:,.0f} messages/s), '
                  f'{mb:.1f} MB, {n_chunks} chunks; {wall / base[0]:.2f}x the time and '
                  f'{mb / base[1]:.2f}x the size of 1 MiB chunks (goal: lose <= 1 s of log '
                  'time on SIGKILL or power cut)')
        print(f'package writer (0.5 s chunks, CRCs, no sync) vs one rosbags Writer.write per '
              f'message (1 MiB chunks, no CRC) ({n_cmp} samples): {wall_slow / wall_fast:.1f}x '
              'faster')
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


if __name__ == '__main__':
    main()
