"""``replay`` as a user runs it (``python -m vehicle_longdyn.cli.replay`` in a subprocess):
every input/output format combination, CSV and bag outputs with the same numbers, exit codes
and one-line errors."""

import os
import re
import subprocess
import sys

import numpy as np
import pytest

from vehicle_longdyn.interfaces import RESULT_BAG_TOPICS
from vehicle_longdyn.io import bags
from vehicle_longdyn.io.config import load_config, load_settings, resolve_config_path
from vehicle_longdyn.io.csvio import read_result_csv, write_pedal_csv
from vehicle_longdyn.io.node_settings import SIM_SETTINGS
from vehicle_longdyn.physics.model import simulate
from vehicle_longdyn.physics.records import OUTPUT_COLUMNS, PedalCycle

CONFIG = resolve_config_path('sedan.yaml')
TIMEOUT_S = 300


def pedal_cycle():
    """20 s: launch in first, second, coast in neutral, brake; a small grade."""
    time = np.round(np.arange(0.0, 20.0, 0.25), 9)
    throttle = np.where(time < 10.0, 0.7, 0.0)
    brake = np.where(time >= 15.0, 0.4, 0.0)
    gear = np.where(time < 5.0, 1, np.where(time < 10.0, 2, 0))
    return PedalCycle(time_s=time, throttle=throttle, brake=brake, gear=gear,
                      road_grade=np.full(len(time), 0.01))


def replay(*args, cwd=None):
    proc = subprocess.run([sys.executable, '-m', 'vehicle_longdyn.cli.replay', *args],
                          capture_output=True, text=True, timeout=TIMEOUT_S, cwd=cwd)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope='module')
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp('replay')
    cycle = pedal_cycle()
    csv_in = str(root / 'in.csv')
    bag_in = str(root / 'in_bag')
    write_pedal_csv(csv_in, cycle)
    bags.write_pedal_bag(bag_in, cycle)
    return root, cycle, csv_in, bag_in


@pytest.fixture(scope='module')
def outputs(inputs):
    """All four combinations, run once for the module."""
    root, cycle, csv_in, bag_in = inputs
    runs = {}
    for src_name, src in (('csv', csv_in), ('bag', bag_in)):
        for dst_name in ('csv', 'bag'):
            dst = str(root / f'out_{src_name}_{dst_name}') + ('.csv' if dst_name == 'csv' else '')
            runs[src_name, dst_name] = (
                dst, replay('--params', CONFIG, '--inputs', src, '--output', dst))
    return runs


def test_every_format_combination_exits_0_with_one_paragraph(outputs):
    for (src, dst), (path, (code, out, err)) in outputs.items():
        assert code == 0, (src, dst, err)
        assert err == ''
        paragraph, _, rest = out.partition('\n')
        assert paragraph.startswith('Replayed ')
        for word in ('s simulated', 'km driven', 'max speed', 'Real-time factor'):
            assert word in paragraph
        # the sedan has a fuel model: the consumption block follows, one line per row
        assert rest.startswith('Consumption:\n  cycle 0-20 s ') and 'L/100 km' in rest
        assert os.path.exists(path)


def test_csv_and_bag_outputs_hold_the_same_numbers(outputs):
    reference = read_result_csv(outputs['csv', 'csv'][0])
    for key, (path, _) in outputs.items():
        result = bags.read_result(path)
        assert len(result) == len(reference), key
        assert np.max(np.abs(result.time_s - reference.time_s)) <= 0.5e-9, key
        for name in OUTPUT_COLUMNS[1:]:
            assert np.array_equal(getattr(result, name), getattr(reference, name)), (key, name)


def test_output_is_the_library_simulation(inputs, outputs):
    _, cycle, _, _ = inputs
    cfg = load_config(CONFIG)
    expected = simulate(cfg, cycle, physics_rate_hz=cfg.simulation.physics_rate_hz,
                        output_rate_hz=load_settings(SIM_SETTINGS, CONFIG).rate_hz)
    got = read_result_csv(outputs['bag', 'csv'][0])
    for name in OUTPUT_COLUMNS:
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name
    summary = outputs['bag', 'csv'][1][1]
    duration = float(re.search(r'([0-9.]+) s simulated', summary).group(1))
    distance = float(re.search(r'([0-9.]+) km driven', summary).group(1))
    v_max = float(re.search(r'max speed ([0-9.]+) km/h', summary).group(1))
    assert duration == pytest.approx(expected.time_s[-1], abs=0.051)
    assert distance == pytest.approx(expected.distance_m[-1] / 1000.0, abs=0.00051)
    assert v_max == pytest.approx(np.max(expected.speed_m_per_s) * 3.6, abs=0.051)
    assert np.max(expected.speed_m_per_s) > 5.0  # the cycle really drives


def test_output_bag_has_the_sim_topics_with_their_types(outputs):
    topics = bags.bag_topics(outputs['csv', 'bag'][0])
    for key, msgtype in RESULT_BAG_TOPICS.items():
        assert topics['/' + key] == msgtype
    meta = bags.read_metadata(outputs['csv', 'bag'][0], '/replay/metadata')
    assert meta['tool'] == 'replay' and meta['physics_rate_hz'] == 1000.0


def test_rates_namespace_and_plot(inputs):
    root, cycle, csv_in, _ = inputs
    out = str(root / 'ns_bag')
    png = str(root / 'run.png')
    code, stdout, err = replay('--params', CONFIG, '--inputs', csv_in, '--output', out,
                               '--physics-rate', '500', '--output-rate', '50',
                               '--namespace', 'car1', '--plot', png)
    assert code == 0, err
    assert 'Plot: ' in stdout
    with open(png, 'rb') as stream:
        assert stream.read(8) == b'\x89PNG\r\n\x1a\n'
    result = bags.read_result_bag(out, namespace='/car1')
    assert np.allclose(np.diff(result.time_s), 0.02, rtol=0, atol=1e-9)
    assert '/car1/speed' in bags.bag_topics(out)
    # an existing output bag needs --overwrite
    code, _, err = replay('--params', CONFIG, '--inputs', csv_in, '--output', out,
                          '--namespace', 'car1')
    assert code == 2 and 'exists already; pass --overwrite' in err
    code, _, err = replay('--params', CONFIG, '--inputs', csv_in, '--output', out,
                          '--namespace', 'car1', '--overwrite')
    assert code == 0, err


def bad_inputs(root):
    header = 'time_s,throttle,brake,gear,road_grade\n'
    files = {
        'nan.csv': header + '0,0,0,1,0\n1,nan,0,1,0\n',
        'gear.csv': header + '0,0,0,1,0\n1,0.5,0,9,0\n',
        'time.csv': header + '0,0,0,1,0\n0,0.5,0,1,0\n',
        'column.csv': 'time_s,throttle,brake,road_grade\n0,0,0,0\n',
    }
    for name, text in files.items():
        (root / name).write_text(text)
    truncated = root / 'truncated_bag'
    if not truncated.exists():
        bags.write_pedal_bag(str(truncated), pedal_cycle())
        mcap = next(truncated.glob('*.mcap'))
        with open(mcap, 'r+b') as stream:
            stream.truncate(os.path.getsize(mcap) // 2)
    return root


ERRORS = [
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/o.csv'], r'IN/nan\.csv:3: throttle'),
    (['--inputs', 'IN/gear.csv', '--output', 'OUT/o.csv'],
     r'IN/gear\.csv:3: gear = 9 does not exist: allowed 0\.\.5'),
    (['--inputs', 'IN/time.csv', '--output', 'OUT/o.csv'], r'IN/time\.csv:3: time'),
    (['--inputs', 'IN/column.csv', '--output', 'OUT/o.csv'], r'IN/column\.csv:1: missing'),
    (['--inputs', 'IN/nothing', '--output', 'OUT/o.csv'], r'IN/nothing: no such bag'),
    (['--inputs', 'IN/nothing.csv', '--output', 'OUT/o.csv'], r'nothing\.csv: no such file'),
    (['--inputs', 'IN/nan.csv'], r'required: --output'),
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/o.csv', '--physics-rate', 'fast'],
     r"--physics-rate: invalid _rate value: 'fast'|'fast' is not a number"),
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/o.csv', '--physics-rate', '-5'],
     r'-5 is invalid: allowed >= 100 and <= 100000 Hz'),
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/o.csv', '--physics-rate', '10'],
     r'10 is invalid: allowed >= 100 and <= 100000 Hz'),
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/o.csv', '--output-rate', '300'],
     r'whole divisor'),
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/missing_dir/o.csv'], r'does not exist'),
    (['--inputs', 'IN/nan.csv', '--output', 'IN/nan.csv'], r'is the input'),
    (['--inputs', 'IN/nan.csv', '--output', 'OUT/o.csv', '--plot', 'OUT/p.pdf'],
     r'expected a \.png'),
]


@pytest.mark.parametrize('args,pattern', ERRORS)
def test_errors_are_one_line_and_exit_2(inputs, tmp_path, args, pattern):
    root = bad_inputs(inputs[0])
    args = [a.replace('IN', str(root)).replace('OUT', str(tmp_path)) for a in args]
    code, out, err = replay('--params', CONFIG, *args)
    assert code == 2
    assert out == ''
    assert err.count('\n') == 1 and err.startswith('replay: error: '), err
    assert 'Traceback' not in err
    assert re.search(pattern.replace('IN', re.escape(str(root))), err), err
    assert not os.path.exists(tmp_path / 'o.csv')


def test_truncated_input_bag_is_replayed_with_one_warning(inputs, tmp_path):
    root = bad_inputs(inputs[0])
    out = tmp_path / 'o.csv'
    code, _, err = replay('--params', CONFIG, '--inputs', str(root / 'truncated_bag'),
                          '--output', str(out))
    assert code == 0, err
    assert err.count('\n') == 1 and err.startswith('replay: warning: '), err
    assert 'truncated_bag' in err and 'truncated' in err and 'bag_repair' in err
    got = read_result_csv(str(out))
    assert 0 < got.time_s[-1] < pedal_cycle().duration_s


def test_bad_config_is_one_line_and_exit_2(inputs, tmp_path):
    _, _, csv_in, _ = inputs
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    vehicle:\n      mass: -3.0\n')
    code, _, err = replay('--params', str(bad), '--inputs', csv_in, '--output',
                          str(tmp_path / 'o.csv'))
    assert code == 2 and err.count('\n') == 1 and 'vehicle.mass' in err, err
    code, _, err = replay('--params', str(tmp_path / 'none.yaml'), '--inputs', csv_in,
                          '--output', str(tmp_path / 'o.csv'))
    assert code == 2 and 'no such params file' in err
