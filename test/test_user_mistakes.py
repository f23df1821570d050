"""Each user mistake of issue 16 gets one line that names the fix (and exit status 2).

Cycle names match in any case (and run); config, parameter and topic names are exact and
refused with a "did you mean"; an unknown config lists the shipped ones; I/O errors are one
line without an errno; every tool follows the one output policy (the folder must exist, an
existing output is replaced only with ``--overwrite``).
"""

from __future__ import annotations

import os

import pytest

from vehicle_longdyn.cli import cycle as cycle_cli
from vehicle_longdyn.cli import performance as performance_cli
from vehicle_longdyn.cli import replay as replay_cli
from vehicle_longdyn.cli.common import describe_os_error
from vehicle_longdyn.io.config import (config_from_flat, ConfigError, read_params_file,
                                       resolve_config_path, shipped_configs)
from vehicle_longdyn.io.cycles import load_speed_cycle, speed_cycle_path
from vehicle_longdyn.io.suggest import did_you_mean, match_name
from vehicle_longdyn.nodes.play import parse_topics, PlayError

SHIPPED = ('diesel_van', 'ev', 'sedan', 'textbook_cpp', 'textbook_ctp')


def one_error_line(capsys):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert 'Errno' not in err and 'Traceback' not in err
    return lines[0]


def test_cycle_names_match_in_any_case_and_by_a_unique_start():
    assert speed_cycle_path('WLTC') == speed_cycle_path('wltc_class3b')
    assert speed_cycle_path('Nedc') == speed_cycle_path('nedc')
    time_upper, speed_upper = load_speed_cycle('US06')
    time_lower, speed_lower = load_speed_cycle('us06')
    assert (time_upper == time_lower).all() and (speed_upper == speed_lower).all()
    assert match_name('u', ['udds', 'us06']) is None          # ambiguous: not guessed


def test_cycle_cli_runs_an_upper_case_name(tmp_path, capsys):
    out = tmp_path / 'p.csv'
    assert cycle_cli.main(['--cycle', 'HWFET', '--params', 'sedan', '--output', str(out)]) == 0
    assert capsys.readouterr().out.startswith('hwfet on sedan.yaml')
    assert out.is_file()


def test_unknown_cycle_suggests_the_closest(capsys):
    assert cycle_cli.main(['--cycle', 'wltp', '--params', 'sedan', '--output', 'x.csv']) == 2
    line = one_error_line(capsys)
    assert "did you mean 'wltc_class3b'?" in line and 'us06' in line


def test_config_names_are_exact_with_a_suggestion_and_the_shipped_list():
    assert tuple(shipped_configs()) == SHIPPED
    for wrong in ('sedn', 'Sedan', 'sedan.yml'):
        with pytest.raises(ConfigError) as info:
            resolve_config_path(wrong)
        text = str(info.value)
        assert "did you mean 'sedan'?" in text, text
        assert all(name in text for name in SHIPPED)


def test_performance_with_a_misspelt_config_is_one_line(capsys):
    assert performance_cli.main(['--params', 'sedn']) == 2
    line = one_error_line(capsys)
    assert line.startswith('performance: error: sedn:') and "did you mean 'sedan'?" in line


def test_missing_params_file_of_a_node_lists_the_shipped_configs(tmp_path):
    with pytest.raises(ConfigError) as info:
        read_params_file(str(tmp_path / 'sedan.yaml'))
    assert 'no such params file' in str(info.value)
    assert all(name in str(info.value) for name in SHIPPED)


def test_parameter_names_are_exact_with_a_suggestion():
    with pytest.raises(ConfigError, match=r"unknown parameter 'vehicle\.mas'; did you mean "
                                          r"'vehicle\.mass'\?"):
        config_from_flat({'vehicle.mas': 1400.0})
    with pytest.raises(ConfigError, match="did you mean 'rate_hz'"):
        config_from_flat({'rate_Hz': 50.0})


def test_topic_names_are_exact_with_a_suggestion():
    with pytest.raises(PlayError, match="did you mean 'throttle'"):
        parse_topics('throtle,brake')
    assert parse_topics('brake,throttle') == ['throttle', 'brake']


def test_did_you_mean_stays_quiet_when_nothing_is_close():
    assert did_you_mean('zzzz', SHIPPED) == ''


def test_missing_output_folder_is_one_line_naming_it(tmp_path, capsys):
    target = tmp_path / 'nodir' / 'x.json'
    assert performance_cli.main(['--params', 'sedan', '--json', str(target)]) == 2
    line = one_error_line(capsys)
    assert f'folder {tmp_path / "nodir"} does not exist' in line
    assert not (tmp_path / 'nodir').exists()


def test_io_errors_are_one_line_without_errno():
    exc = PermissionError(13, 'Permission denied', '/root/x.json')
    assert describe_os_error(exc) == '/root/x.json: permission denied'
    assert 'Errno' not in describe_os_error(FileNotFoundError(2, 'No such file or directory',
                                                              'a.csv'))


@pytest.mark.parametrize('output', ['out.csv', 'out_bag'])
def test_an_existing_output_is_replaced_only_with_overwrite(output, tmp_path, capsys):
    pedals = tmp_path / 'p.csv'
    pedals.write_text('time_s,throttle,brake,gear,road_grade\n0,0.3,0,1,0\n2,0.3,0,1,0\n')
    out = str(tmp_path / output)
    args = ['--params', 'sedan', '--inputs', str(pedals), '--output', out]
    assert replay_cli.main(args) == 0
    capsys.readouterr()
    before = os.path.getmtime(out)
    assert replay_cli.main(args) == 2
    assert 'exists already; pass --overwrite to replace it' in one_error_line(capsys)
    assert os.path.getmtime(out) == before                    # nothing is lost
    assert replay_cli.main(args + ['--overwrite']) == 0


def test_performance_refuses_to_replace_its_plots_without_overwrite(tmp_path, capsys):
    from vehicle_longdyn.io.plots_performance import PLOT_FILES
    plots = tmp_path / 'plots'
    plots.mkdir()
    (plots / PLOT_FILES[0]).write_bytes(b'old')
    assert performance_cli.main(['--params', 'textbook_cpp', '--plot', str(plots)]) == 2
    assert f'{PLOT_FILES[0]} exists already' in one_error_line(capsys)
    assert (plots / PLOT_FILES[0]).read_bytes() == b'old'


def test_sweep_follows_the_output_policy_for_a_missing_folder(tmp_path, capsys):
    from vehicle_longdyn.cli import sweep as sweep_cli
    study = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         'config', 'studies', 'example.yaml')
    target = tmp_path / 'nodir' / 'results'
    assert sweep_cli.main([study, '--output', str(target), '--scheduler', 'none']) == 2
    assert f'folder {tmp_path / "nodir"} does not exist' in one_error_line(capsys)
    assert not (tmp_path / 'nodir').exists()


def test_a_bag_without_speed_names_the_topics_it_has(tmp_path, capsys):
    import numpy as np

    from vehicle_longdyn.cli.coastdown_fit import main as fit_main
    from vehicle_longdyn.io.bags import write_pedal_bag
    from vehicle_longdyn.physics.records import PedalCycle
    bag = tmp_path / 'pedals'
    write_pedal_bag(str(bag), PedalCycle(time_s=np.array([0.0, 1.0]), throttle=np.zeros(2),
                                         brake=np.zeros(2), gear=np.zeros(2, dtype=int),
                                         road_grade=np.zeros(2)))
    with pytest.raises(SystemExit) as info:
        fit_main([str(bag), str(bag)])
    assert info.value.code == 2
    line = one_error_line(capsys)
    assert 'no speed topic' in line and '/throttle' in line and '/gear' in line
