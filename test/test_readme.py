"""The README can be followed literally: its commands run (or name real things) as written.

Every ```bash block is preceded by a marker comment (the rule is in the README source):

``readme: venv``  run here, in bash with ``set -eo pipefail``, after ``source setup-env.sh``,
                  in a scratch directory that links the repository's files (the commands
                  write there, never into the repository);
``readme: long``  runs in the venv but takes minutes or does not end: checked, not run;
``readme: ros``   needs a stock ROS 2 install: checked, not run.

"Checked": every executable of ours that a command names exists (setup.py), every ``--flag``
given to a CLI tool is one its parser takes, and every ``-p name:=value`` given to one of our
nodes is one of its parameters. Every ```python block is run (the Python API section).
"""

from __future__ import annotations

import importlib
import os
import re
import shlex
import subprocess
import sys

import pytest

from conftest import REPO
from test_help import console_scripts

README = os.path.join(REPO, 'README.md')
MARKERS = ('venv', 'long', 'ros')
RUN_TIMEOUT_S = 600.0     # the venv blocks together take well under a minute on 2 cores
CLI_MODULES = {'replay': 'vehicle_longdyn.cli.replay', 'cycle': 'vehicle_longdyn.cli.cycle',
               'performance': 'vehicle_longdyn.cli.performance',
               'coastdown_fit': 'vehicle_longdyn.cli.coastdown_fit',
               'sweep': 'vehicle_longdyn.cli.sweep',
               'play': 'vehicle_longdyn.nodes.play', 'sweep': 'vehicle_longdyn.cli.sweep'}
NODE_SPECS = {'sim': ('vehicle_longdyn.nodes.settings', 'sim_parameter_specs'),
              'coastdown': ('vehicle_longdyn.nodes.coastdown', 'settings_specs'),
              'cruise': ('vehicle_longdyn.nodes.cruise', 'settings_specs')}
ROS_PARAMETERS = {'use_sim_time'}     # declared by rclpy on every node
SHELL_WORDS = {'make', 'source', 'cd', 'mkdir', 'git', 'colcon', 'rosdep', 'ros2', 'python',
               'export', 'kill', 'ls', 'dask', 'echo', 'sudo'}


def blocks(text=None):
    """``(language, marker or None, code, line number)`` of every fenced block."""
    text = open(README, encoding='utf-8').read() if text is None else text
    found = []
    pattern = re.compile(r'^(?P<indent>[ \t]*)```(?P<lang>[\w-]*)[ \t]*\n(?P<code>.*?)^[ \t]*```',
                         re.M | re.S)
    for match in pattern.finditer(text):
        before = text[:match.start()].rstrip('\n').splitlines()
        previous = before[-1].strip() if before else ''
        marker = re.fullmatch(r'<!--\s*readme:\s*(\w+)\s*-->', previous)
        code = '\n'.join(line[len(match.group('indent')):]
                         for line in match.group('code').splitlines())
        found.append((match.group('lang'), marker.group(1) if marker else None, code,
                      text[:match.start()].count('\n') + 1))
    return found


def commands(code):
    """The commands of a shell block: continuations joined, comments dropped, split on ; &&."""
    joined = re.sub(r'\\\n\s*', ' ', code)
    out = []
    for line in joined.splitlines():
        try:
            words = shlex.split(line, comments=True)
        except ValueError:
            words = line.split()
        current = []
        for word in words:
            if word in ('&&', ';', '||', '|', '&'):
                if current:
                    out.append(current)
                current = []
            else:
                current.append(word)
        if current:
            out.append(current)
    return out


def _node_parameters(name):
    module, func = NODE_SPECS[name]
    return {n for n, _, _ in getattr(importlib.import_module(module), func)()} | ROS_PARAMETERS


def _cli_options(name):
    parser = importlib.import_module(CLI_MODULES[name]).build_parser()
    return {s for action in parser._actions for s in action.option_strings}


def check_command(words):
    """Problems with one command (empty when it names only real things)."""
    if words[:2] == ['ros2', 'run']:
        if len(words) < 4 or words[2] != 'vehicle_longdyn':
            return []          # somebody else's package (my_pkg)
        words = words[3:]
    elif words[:1] == ['ros2']:
        return []
    name = words[0]
    ours = set(console_scripts())
    if name not in ours:
        if name in SHELL_WORDS or '=' in name:
            return []
        return [f'{name}: not an executable of this package nor a known shell command']
    problems = []
    own, ros = (words[1:words.index('--ros-args')], words[words.index('--ros-args') + 1:]) \
        if '--ros-args' in words else (words[1:], [])
    if name in CLI_MODULES:
        options = _cli_options(name)
        problems += [f'{name}: no flag {w}' for w in own
                     if w.startswith('-') and w.split('=')[0] not in options]
    elif any(w.startswith('-') and w not in ('-h', '--help') for w in own):
        problems.append(f'{name}: a node takes only -h/--help before --ros-args: {own}')
    if name in NODE_SPECS:
        known = _node_parameters(name)
        for i, word in enumerate(ros[:-1]):
            if word == '-p':
                param = ros[i + 1].split(':=')[0]
                if param not in known:
                    problems.append(f'{name}: no parameter {param}')
    return problems


def test_contents_list_every_section_in_order():
    text = open(README, encoding='utf-8').read()
    body = re.sub(r'^```.*?^```', '', text, flags=re.M | re.S)
    sections = [h for h in re.findall(r'^## (.+)$', body, re.M) if h != 'Contents']
    contents = text[text.index('## Contents'):].split('\n## ', 1)[0]
    listed = re.findall(r'^- \[(.+?)\]\(#([\w-]+)\)$', contents, re.M)
    assert [title for title, _ in listed] == sections
    from test_docs_references import slug
    for title, anchor in listed:
        assert anchor == slug(title), (title, anchor)


def test_every_shell_block_has_a_marker():
    unmarked = [line for lang, marker, _, line in blocks() if lang in ('bash', 'sh')
                and marker not in MARKERS]
    assert not unmarked, f'README.md: ```bash blocks without <!-- readme: venv|long|ros --> ' \
                         f'at lines {unmarked}'


def test_every_command_names_real_executables_flags_and_parameters():
    problems = []
    for lang, _, code, line in blocks():
        if lang in ('bash', 'sh'):
            for words in commands(code):
                problems += [f'README.md:{line}: {p}' for p in check_command(words)]
    assert not problems, '\n'.join(problems)


def test_the_checker_catches_mistakes():
    assert check_command(['replay', '--param', 'sedan'])
    assert check_command(['ros2', 'run', 'vehicle_longdyn', 'sim', '--ros-args', '-p',
                          'vehicle.mas:=1.0'])
    assert check_command(['simm', '--help'])
    assert not check_command(['ros2', 'run', 'vehicle_longdyn', 'coastdown', '--ros-args',
                              '-p', 'runs:=4', '-p', 'use_sim_time:=true'])


@pytest.fixture
def scratch(tmp_path):
    """A directory that looks like the repository root, where the commands may write."""
    for entry in os.listdir(REPO):
        if entry not in ('build', 'log', 'out', '.git'):
            os.symlink(os.path.join(REPO, entry), tmp_path / entry)
    return tmp_path


def _environment_step():
    """``source setup-env.sh`` on the venv path; else (a stock install) the installed prefix."""
    if os.path.isfile(os.path.join(REPO, 'install', 'setup.bash')) and \
            os.path.isdir(os.path.join(REPO, '.venv')):
        return f'source {shlex.quote(os.path.join(REPO, "setup-env.sh"))} > /dev/null\n'
    from ament_index_python.packages import get_package_prefix
    prefix = get_package_prefix('vehicle_longdyn')
    bin_dir = shlex.quote(os.path.join(prefix, 'lib', 'vehicle_longdyn'))
    config = shlex.quote(os.path.join(prefix, 'share', 'vehicle_longdyn', 'config'))
    return f'export PATH={bin_dir}:$PATH\nexport CONFIG={config}\n'


def test_venv_blocks_run_as_written(scratch, ros_domain):
    venv = [(code, line) for lang, marker, code, line in blocks() if marker == 'venv']
    assert venv, 'README.md has no runnable (readme: venv) block'
    for code, line in venv:
        script = 'set -eo pipefail\n' + _environment_step() + code
        proc = subprocess.run(['bash', '-c', script], cwd=str(scratch), capture_output=True,
                              text=True, timeout=RUN_TIMEOUT_S,
                              env=dict(os.environ, MPLBACKEND='Agg'))
        assert proc.returncode == 0, (f'README.md:{line}: exit {proc.returncode}\n{code}\n'
                                      f'--- stdout\n{proc.stdout[-3000:]}\n'
                                      f'--- stderr\n{proc.stderr[-3000:]}')


def test_python_blocks_run(tmp_path):
    python = [(code, line) for lang, _, code, line in blocks() if lang == 'python']
    assert python, 'README.md has no Python API example'
    for code, line in python:
        proc = subprocess.run([sys.executable, '-c', code], cwd=str(tmp_path),
                              capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                              env=dict(os.environ, MPLBACKEND='Agg'))
        assert proc.returncode == 0, f'README.md:{line}:\n{code}\n{proc.stderr[-3000:]}'


def _clean_env():
    return {'HOME': os.environ.get('HOME', '/tmp'), 'PATH': '/usr/bin:/bin',
            'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', '0')}


def test_setup_env_is_the_one_environment_step(tmp_path):
    """In a clean shell, ``source setup-env.sh`` gives the venv, ROS, the executables, CONFIG."""
    venv_path = os.path.isdir(os.path.join(REPO, '.venv')) and \
        os.path.isfile(os.path.join(REPO, 'install', 'setup.bash'))
    script = (f'cd {shlex.quote(str(tmp_path))} && source {shlex.quote(REPO)}/setup-env.sh && '
              'command -v sim replay && python -c "import rclpy, vehicle_longdyn" && '
              'test -f "$CONFIG/sedan.yaml" && echo "AMENT=$AMENT_PREFIX_PATH"')
    proc = subprocess.run(['bash', '-c', script], capture_output=True, text=True, timeout=120,
                          env=_clean_env())
    if venv_path:
        assert proc.returncode == 0, proc.stderr
        lib = os.path.join(REPO, 'install', 'vehicle_longdyn', 'lib', 'vehicle_longdyn')
        assert os.path.join(lib, 'sim') in proc.stdout
        assert os.path.join(REPO, '.venv') in proc.stdout.split('AMENT=')[1]
    else:   # a stock ROS workspace: there is no venv to activate, and it says what to do
        assert proc.returncode != 0 and "run 'make build'" in proc.stderr
    assert os.listdir(tmp_path) == []


def test_setup_env_says_what_to_do_before_the_build(tmp_path):
    copy = tmp_path / 'setup-env.sh'
    copy.write_text(open(os.path.join(REPO, 'setup-env.sh'), encoding='utf-8').read())
    proc = subprocess.run(['bash', '-c', f'source {shlex.quote(str(copy))}; echo "rc=$?"'],
                          capture_output=True, text=True, timeout=60, env=_clean_env())
    assert f"{tmp_path}/.venv does not exist; run 'make build'" in proc.stderr
    assert 'rc=' in proc.stdout        # the user's shell survives (no exit)
