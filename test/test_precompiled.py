"""The kernel's ahead-of-time compiled entries (physics/precompiled.py, physics/aot_build.py).

A copy of the package is built with its module (as ``colcon build`` does) once per test
session; fresh processes on that copy run without numba, and their results are compared to
the bit with numba's JIT in this process (the same sources).
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import textwrap

import numpy as np
import pytest

from vehicle_longdyn.physics import layout, precompiled

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
BUILD_TIMEOUT_S = 1800
RUN_TIMEOUT_S = 900
COLUMNS = ('time_s', 'speed_m_per_s', 'wheel_speed_rad_per_s', 'tractive_force_n', 'slip',
           'engine_speed_rad_per_s', 'gear', 'distance_m', 'acceleration_m_per_s2',
           'front_wheel_speed_rad_per_s', 'rear_wheel_speed_rad_per_s', 'fuel_rate_g_per_s',
           'fuel_g', 'battery_power_w', 'battery_soc', 'front_slip', 'rear_slip',
           'front_tyre_force_n', 'rear_tyre_force_n', 'front_normal_load_n',
           'rear_normal_load_n')

# the runs compared: (config file, flat overrides, cycle name, physics rate); every entry is
# reached: the kernel's loop and energy, the axle loads, an initial gear, actuator dead times
CASES = (
    ('sedan', {}, 'random', 1000.0),
    ('sedan', {}, 'random', 100.0),
    ('sedan', {'initial.speed': 12.0, 'initial.gear': 3}, 'random', 1000.0),
    ('ev', {'motor.torque_dead_time': 0.05, 'motor.torque_time_constant': 0.1,
            'brakes.dead_time': 0.03}, 'random', 1000.0),
    ('diesel_van', {}, 'random', 1000.0),
    ('textbook_cpp', {}, 'launch', 1000.0),
    ('textbook_ctp', {}, 'launch', 1000.0),
)

# run in a fresh process: each case (config path, overrides, rate, cycle columns) through
# simulate; the results and what ran them as JSON (floats round-trip exactly)
CHILD = textwrap.dedent("""
    import json, sys
    import numpy as np
    from vehicle_longdyn.io.config import config_from_flat, load_config
    from vehicle_longdyn.physics import layout
    from vehicle_longdyn.physics.model import simulate
    from vehicle_longdyn.physics.records import PedalCycle

    with open(sys.argv[1]) as f:
        cases, columns = json.load(f)
    out = []
    for path, flat, rate, cycle in cases:
        result = simulate(config_from_flat(flat, load_config(path)), PedalCycle(**cycle),
                          physics_rate_hz=rate)
        out.append({'columns': {c: np.asarray(getattr(result, c)).tolist() for c in columns},
                    'energy': result.energy})
    print(json.dumps({'runs': out, 'numba': 'numba' in sys.modules,
                      'compiled_by': layout.compiled_by()}))
""")


def _cycle(name, n_gears):
    """A full-throttle launch and full brake stop, or 40 s of seeded random pedals and grade."""
    if name == 'launch':
        return {'time_s': [0.0, 4.0, 6.0], 'throttle': [1.0, 0.0, 0.0],
                'brake': [0.0, 1.0, 1.0], 'gear': [1, 1, 1], 'road_grade': [0.0] * 3}
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 40.0, 1.0)
    brake = np.where(rng.uniform(size=t.size) < 0.25, rng.uniform(0.1, 0.8, t.size), 0.0)
    return {'time_s': t.tolist(),
            'throttle': np.where(brake > 0, 0.0, rng.uniform(0, 1, t.size)).tolist(),
            'brake': brake.tolist(),
            'gear': np.minimum(1 + np.arange(t.size) // 8, max(n_gears, 1)).tolist(),
            'road_grade': rng.uniform(-0.05, 0.05, t.size).tolist()}


def _cases():
    from vehicle_longdyn.io.config import config_from_flat, load_config
    cases = []
    for name, flat, cycle, rate in CASES:
        path = str(CONFIG / f'{name}.yaml')
        n_gears = config_from_flat(flat, load_config(path)).n_gears
        cases.append((path, flat, rate, _cycle(cycle, n_gears)))
    return cases


def _jit_runs(cases):
    """The same runs with numba's JIT in this process (the same sources)."""
    from vehicle_longdyn.io.config import config_from_flat, load_config
    from vehicle_longdyn.physics.model import simulate
    from vehicle_longdyn.physics.records import PedalCycle
    layout.materialize()
    assert layout.compiled_by() == 'numba'
    return [simulate(config_from_flat(flat, load_config(path)), PedalCycle(**cycle),
                     physics_rate_hz=rate) for path, flat, rate, cycle in cases]


# the sim node's tick (physics/frame_tick.py through nodes/compiled_tick.OutputFrame, as the
# node calls it) and Simulator.state, in a fresh process: every value and every copied byte
# of each tick as JSON, and what ran them. The copy table sends every float and int value's
# bytes to a buffer (the node's tables send them into its messages: test_compiled_tick).
TICK_RUNS = textwrap.dedent("""
    import numpy as np
    from vehicle_longdyn.io.config import load_config
    from vehicle_longdyn.nodes import compiled_tick as CT
    from vehicle_longdyn.physics import frame_tick
    from vehicle_longdyn.physics.model import Simulator

    def sim_ticks(path, n_ticks=400, steps=10):
        sim = Simulator(load_config(path), physics_rate_hz=1000.0)
        frame = CT.OutputFrame([])
        n_f, n_i = len(CT.FLOAT_VALUES), len(CT.INT_VALUES)
        frame.buffer = np.zeros(8 * (n_f + n_i), dtype=np.uint8)
        frame.table = np.array([(frame_tick.FLOAT, 8 * i, 8 * i, 8) for i in range(n_f)]
                               + [(frame_tick.INT, 8 * i, 8 * (n_f + i), 8)
                                  for i in range(n_i)], dtype=np.int64)
        rng = np.random.default_rng(3)
        out = []
        for k in range(n_ticks):
            if k == n_ticks // 2:
                sim.reset()                      # new arrays: the frame binds them again
            brake = rng.uniform(0.2, 1.0) if rng.uniform() < 0.1 else 0.0
            frame.inputs[:] = (0.0 if brake else rng.uniform(0.6, 1.0), brake,
                               min(1 + k // 100, sim.config.n_gears),
                               rng.uniform(-0.05, 0.05), steps)
            frame.set_stamp(k // 100, (k % 100) * 10_000_000)
            finite = frame.tick(*sim.kernel_arrays, sim.dt)
            state = sim.state
            out.append([bool(finite), frame.values.tolist(), frame.ivalues.tolist(),
                        frame.buffer.tobytes().hex(), state.speed_m_per_s,
                        state.engine_torque_nm])
        return out, type(frame._tick).__name__
""")
TICKS = TICK_RUNS + textwrap.dedent("""
    import json, sys
    from vehicle_longdyn.physics import layout
    runs = [sim_ticks(path) for path in sys.argv[1:]]
    print(json.dumps({'runs': runs, 'numba': 'numba' in sys.modules,
                      'compiled_by': layout.compiled_by()}))
""")


def _env(root, **extra):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(root)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    env.pop('VEHICLE_LONGDYN_JIT', None)
    env.pop(precompiled.DISABLE_ENV, None)
    env.update(extra)
    return env


def _python(root, args, timeout=RUN_TIMEOUT_S, **extra):
    return subprocess.run([sys.executable] + list(args), capture_output=True, text=True,
                          env=_env(root, **extra), timeout=timeout, cwd=str(root))


def _copy_package(dest: pathlib.Path) -> pathlib.Path:
    """The package's sources (and numba's cache beside them, mtimes kept, so a warm cache
    stays valid) without any module built before."""
    shutil.copytree(ROOT / 'vehicle_longdyn', dest / 'vehicle_longdyn',
                    ignore=shutil.ignore_patterns('_aot_kernel*', '.aot_build-*'))
    return dest


@pytest.fixture(scope='module')
def built(tmp_path_factory):
    """A copy of the package with its module built by ``aot_build`` (as setup.py runs it)."""
    root = _copy_package(tmp_path_factory.mktemp('aot'))
    physics = root / 'vehicle_longdyn' / 'physics'
    proc = _python(root, ['-m', 'vehicle_longdyn.physics.aot_build', str(physics)],
                   timeout=BUILD_TIMEOUT_S, VEHICLE_LONGDYN_AOT='0')
    print(proc.stdout.strip())
    compiler = (sysconfig.get_config_var('CC') or 'cc').split()[0]
    if proc.returncode != 0 and shutil.which(compiler) is None:
        pytest.skip(f'no C compiler ({compiler}) on this machine: {proc.stdout.strip()}')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert len(list(physics.glob('_aot_kernel*'))) == 1
    assert not list(physics.glob('.aot_build-*'))           # its scratch folder removed
    again = _python(root, ['-m', 'vehicle_longdyn.physics.aot_build', str(physics)],
                    VEHICLE_LONGDYN_AOT='0')
    assert again.returncode == 0 and 'is up to date' in again.stdout, again.stdout
    return root


def test_every_case_without_numba_equals_the_jit_to_the_bit(built, tmp_path):
    cases = _cases()
    spec = tmp_path / 'cases.json'
    spec.write_text(json.dumps([cases, COLUMNS]))
    proc = _python(built, ['-c', CHILD, str(spec)])
    assert proc.returncode == 0, proc.stderr
    child = json.loads(proc.stdout)
    assert child['numba'] is False and child['compiled_by'] == 'ahead-of-time'
    assert len(child['runs']) == len(CASES)
    for case, run, result in zip(CASES, child['runs'], _jit_runs(cases)):
        assert len(result) > 100
        for column in COLUMNS:
            expected = np.asarray(getattr(result, column))
            got = np.asarray(run['columns'][column], dtype=expected.dtype)
            assert np.array_equal(got, expected), (case, column)   # bit for bit
        assert run['energy'] == result.energy, case


def test_the_sim_tick_without_numba_equals_the_jit_to_the_bit(built):
    """The sim node's tick and ``Simulator.state`` are entries: a fresh build's first sim
    compiles nothing (test_node_sim_warmup) and ticks the same numbers and bytes."""
    paths = [str(CONFIG / f'{name}.yaml') for name in ('sedan', 'ev', 'diesel_van')]
    proc = _python(built, ['-c', TICKS, *paths])
    assert proc.returncode == 0, proc.stderr
    child = json.loads(proc.stdout)
    assert child['numba'] is False and child['compiled_by'] == 'ahead-of-time'
    layout.materialize()          # the reference: numba's JIT in this process
    namespace = {}
    exec(TICK_RUNS, namespace)    # noqa: S102 - the child's code, run here
    reference = [json.loads(json.dumps(namespace['sim_ticks'](path))) for path in paths]
    for path, (ahead, kind), (numba_run, numba_kind) in zip(paths, child['runs'], reference):
        assert kind != numba_kind, (kind, numba_kind)      # the entry, not a dispatcher
        assert len(ahead) == len(numba_run) == 400
        assert all(tick[0] for tick in ahead), path        # every tick finite
        assert max(tick[4] for tick in ahead) > 3.0, path  # the car drove
        assert ahead == numba_run, path                    # values and bytes, to the bit


def test_replay_of_a_two_row_csv_imports_neither_numba_nor_scipy(built, tmp_path):
    csv = tmp_path / 'two_rows.csv'
    csv.write_text('time_s,throttle,brake,gear,road_grade\n0.0,0.3,0.0,1,0.0\n'
                   '1.0,0.3,0.0,1,0.0\n')
    code = ('import sys; from vehicle_longdyn.cli import replay; '
            'code = replay.main(sys.argv[1:]); '
            'print("imported:", sorted({m.split(".")[0] for m in sys.modules} '
            '& {"numba", "scipy", "llvmlite", "rosbags", "matplotlib"})); sys.exit(code)')
    outputs = {}
    for aot in ('1', '0'):
        out = tmp_path / f'out_{aot}.csv'
        proc = _python(built, ['-c', code, '--params', str(CONFIG / 'sedan.yaml'), '--inputs',
                               str(csv), '--output', str(out)], VEHICLE_LONGDYN_AOT=aot)
        assert proc.returncode == 0, proc.stderr
        outputs[aot] = (proc.stdout, out.read_text())
    assert 'imported: []' in outputs['1'][0]
    assert 'ahead-of-time compiled kernel' in outputs['1'][0]
    assert "imported: ['llvmlite', 'numba'" in outputs['0'][0]
    assert outputs['1'][1] == outputs['0'][1]                 # the same CSV, byte for byte


def test_a_module_of_other_sources_or_arguments_off_its_signature_go_to_the_jit(built):
    code = textwrap.dedent(f"""
        import sys
        import numpy as np
        from vehicle_longdyn.io.config import load_config
        from vehicle_longdyn.physics import kernel as K, layout, precompiled
        from vehicle_longdyn.physics import vehicle as VH
        from vehicle_longdyn.physics.components import pack
        print(precompiled.load('0' * 64) is None,
              precompiled.load(layout.source_digest()) is not None)
        p, tab = pack(load_config({str(CONFIG / 'sedan.yaml')!r}))
        ahead = VH.static_loads(p, 1.0, 0.0)
        print('numba' in sys.modules, layout.compiled_by())
        strided = np.repeat(p, 2)[::2]                # the same values, not contiguous
        jit = VH.static_loads(strided, 1.0, 0.0)
        print('numba' in sys.modules, layout.compiled_by(), type(K.run).__name__,
              ahead == jit, ahead[0] > 1000.0)
    """)
    proc = _python(built, ['-c', code])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['True', 'True', 'False', 'ahead-of-time',
                                   'True', 'numba', 'CPUDispatcher', 'True', 'True']


def test_a_batch_on_threads_runs_on_numba_which_releases_the_gil(built):
    code = textwrap.dedent(f"""
        import sys
        import vehicle_longdyn as vl
        from vehicle_longdyn.physics import layout
        config = vl.load_config({str(CONFIG / 'sedan.yaml')!r})
        cycle = vl.PedalCycle(time_s=[0.0, 2.0], throttle=[0.5, 0.5], brake=[0.0, 0.0],
                              gear=[1, 1], road_grade=[0.0, 0.0])
        one = vl.simulate(config, cycle, physics_rate_hz=1000.0)
        print(layout.compiled_by())
        many = vl.simulate_many([config, config], cycle, physics_rate_hz=1000.0, workers=2)
        print(layout.compiled_by(), all((r.speed_m_per_s == one.speed_m_per_s).all()
                                        for r in many))
    """)
    proc = _python(built, ['-c', code])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['ahead-of-time', 'numba', 'True']


def test_an_entry_called_from_another_thread_runs_on_numba(built):
    code = textwrap.dedent(f"""
        import sys, threading
        import vehicle_longdyn as vl
        from vehicle_longdyn.physics import layout
        config = vl.load_config({str(CONFIG / 'sedan.yaml')!r})
        cycle = vl.PedalCycle(time_s=[0.0, 2.0], throttle=[0.5, 0.5], brake=[0.0, 0.0],
                              gear=[1, 1], road_grade=[0.0, 0.0])
        results = []
        worker = threading.Thread(target=lambda: results.append(
            vl.simulate(config, cycle, physics_rate_hz=1000.0)))
        worker.start()
        worker.join()
        print('numba' in sys.modules, layout.compiled_by(), len(results[0]))
    """)
    proc = _python(built, ['-c', code])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['True', 'numba', '201']


def test_without_a_c_compiler_nothing_is_built_and_the_reason_is_one_line(tmp_path):
    root = _copy_package(tmp_path)
    physics = root / 'vehicle_longdyn' / 'physics'
    proc = _python(root, ['-m', 'vehicle_longdyn.physics.aot_build', str(physics)],
                   timeout=BUILD_TIMEOUT_S, VEHICLE_LONGDYN_AOT='0', CC='/bin/false')
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('aot_build: not built (')
    assert 'compiled by numba on first use' in lines[0]
    assert not list(physics.glob('_aot_kernel*')) and not list(physics.glob('.aot_build-*'))


def test_each_entry_is_the_specialisation_the_jit_compiles_for_simulate():
    from numba.core import sigutils
    from vehicle_longdyn.io.config import load_config
    from vehicle_longdyn.nodes import compiled_tick as CT
    from vehicle_longdyn.physics.model import Simulator
    _jit_runs(_cases())           # every entry called from Python with its real arguments
    sim = Simulator(load_config(str(CONFIG / 'sedan.yaml')), physics_rate_hz=1000.0)
    frame = CT.OutputFrame([])    # and the sim node's tick, as the node calls it
    frame.inputs[:] = (0.5, 0.0, 1, 0.0, 10)
    assert frame.tick(*sim.kernel_arrays, sim.dt)
    assert sim.state.speed_m_per_s > 0.0
    for entry in precompiled.ENTRIES:
        module = __import__(entry.module, fromlist=[entry.function])
        dispatcher = getattr(module, entry.function)
        args, returns = sigutils.normalize_signature(entry.signature)
        compiled = {sig.args: sig.return_type for sig in dispatcher.nopython_signatures}
        assert tuple(args) in compiled, (entry.name, compiled)
        assert compiled[tuple(args)] == returns, entry.name


@pytest.mark.parametrize('kind, value, ok', [
    ('f8', 1.0, True), ('f8', np.float64(1.0), True), ('f8', 1, False),
    ('f8', np.float32(1.0), False), ('f8', True, False),
    ('i8', 3, True), ('i8', np.int64(3), True), ('i8', np.int32(3), False),
    ('i8', True, False), ('i8', 2 ** 63, False), ('i8', 3.0, False),
    ('f8[::1]', np.zeros(3), True), ('f8[::1]', np.zeros(3, np.float32), False),
    ('f8[::1]', np.zeros(6)[::2], False), ('f8[::1]', np.zeros((2, 3)), False),
    ('f8[::1]', np.zeros(3).astype('>f8'), False), ('f8[::1]', [0.0, 1.0], False),
    ('i8[::1]', np.zeros(3, np.int64), True), ('i8[::1]', np.zeros(3, np.int32), False),
    ('f8[:, ::1]', np.zeros((2, 3)), True), ('f8[:, ::1]', np.zeros((3, 2)).T, False),
    ('f8[:, ::1]', np.zeros(3), False),
])
def test_an_argument_matches_only_its_exact_type(kind, value, ok):
    entry = precompiled.Entry('x', 'm', 'f', 'f8', (kind,))
    assert precompiled.arguments_match(entry, (value,)) is ok
    assert not precompiled.arguments_match(entry, ())            # the count too


def test_a_read_only_array_is_not_an_entry_argument():
    frozen = np.zeros(3)
    frozen.flags.writeable = False
    entry = precompiled.Entry('x', 'm', 'f', 'f8', ('f8[::1]',))
    assert not precompiled.arguments_match(entry, (frozen,))


def test_the_entries_name_compiled_functions_of_the_kernel_once_each():
    names = [entry.name for entry in precompiled.ENTRIES]
    assert len(set(names)) == len(names) and 'stamp' not in names
    for entry in precompiled.ENTRIES:
        module = __import__(entry.module, fromlist=[entry.function])
        function = getattr(module, entry.function)
        assert function.py_func.__name__ == entry.function
        assert precompiled.entry_of(entry.module, entry.function) is entry
        assert entry.signature == f'{entry.returns}({", ".join(entry.arguments)})'
