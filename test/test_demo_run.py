"""The demo (``make demo``): a short run end to end, and its plot and option handling.

The run starts ``python -m vehicle_longdyn.demo`` as ``make demo`` does (the installed ``sim``
and ``play`` as children, its own ROS_DOMAIN_ID, localhost discovery), cut to
:data:`DURATION_S` of the shipped WLTC pedal bag at :data:`REAL_TIME_FACTOR`, and checks what a
user gets: exit 0, the printed paths, an MCAP rosbag2 with the sim's output topics and types
(read by rosbags through our reader and by ``mcap`` independently), covering the run, and a PNG.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import numpy as np

from bag_checks import check_bag
from vehicle_longdyn.demo import RECORDED_TOPICS, main
from vehicle_longdyn.interfaces import OUTPUT_TOPICS
from vehicle_longdyn.io.bags import bag_topics, read_result_bag
from vehicle_longdyn.io.plots_demo import plot_demo
from vehicle_longdyn.physics.records import SimResult

DURATION_S = 60.0
REAL_TIME_FACTOR = 20.0
RUN_TIMEOUT_S = 300.0
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
EXPECTED_TYPES = {'/' + name: OUTPUT_TOPICS[name] for name in RECORDED_TOPICS}


def png_size(path):
    """(width, height) from the IHDR chunk."""
    with open(path, 'rb') as stream:
        head = stream.read(24)
    assert head[:8] == PNG_MAGIC, f'{path} is not a PNG'
    return int.from_bytes(head[16:20], 'big'), int.from_bytes(head[20:24], 'big')


def test_short_demo_run_writes_bag_and_plot(ros_domain, tmp_path):
    out = tmp_path / 'demo'
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), PYTHONUNBUFFERED='1')
    cmd = [sys.executable, '-m', 'vehicle_longdyn.demo', '--out', str(out),
           '--duration', f'{DURATION_S:g}', '--real-time-factor', f'{REAL_TIME_FACTOR:g}']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                            text=True, cwd=str(tmp_path))
    try:
        text, _ = proc.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)     # the demo stops its children on SIGINT
            try:
                proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0, text
    bag, plot = out / 'outputs', out / 'demo.png'
    assert re.search(rf'bag +{re.escape(str(bag))} +\([\d.]+ [kMG]?B, '
                     rf'{len(RECORDED_TOPICS)} topics', text), text
    assert re.search(rf'plot +{re.escape(str(plot))}', text), text
    assert re.search(r't = +[0-9.]+ / 60 s +speed +[0-9.]+ km/h \(target +[0-9.]+\) +gear',
                     text), 'no status line:\n' + text

    # the bag: exactly the sim's output topics with their ROS types, MCAP storage
    assert (bag / 'metadata.yaml').is_file()
    mcaps = sorted(bag.glob('*.mcap'))
    assert len(mcaps) == 1
    assert bag_topics(bag) == EXPECTED_TYPES
    check_bag(str(bag))      # log time = receive time: a busy recorder leaves short gaps
    from mcap.reader import make_reader
    with open(mcaps[0], 'rb') as stream:
        summary = make_reader(stream).get_summary()
    channels = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert channels == EXPECTED_TYPES
    assert all(c.message_encoding == 'cdr' for c in summary.channels.values())
    counts = summary.statistics.channel_message_counts
    assert all(counts.get(cid, 0) > 0 for cid in summary.channels)

    # it covers the run, in sim time, and the car drove (WLTC: off at 11 s, ~45 km/h by 35 s)
    with np.errstate(divide='ignore', invalid='ignore'):
        # receive-time log stamps (ros2 bag record semantics) may repeat: the acceleration
        # gradient is not what is checked here
        result = read_result_bag(bag)
    assert result.time_s[0] < 5.0 and result.time_s[-1] >= DURATION_S - 0.1
    assert np.all(np.diff(result.time_s) >= 0.0)
    assert np.max(result.speed_m_per_s) * 3.6 > 20.0

    width, height = png_size(plot)
    assert width >= 800 and height >= 600
    assert not any(line.startswith('Traceback') for line in text.splitlines()), text


def test_plot_demo_writes_a_png(tmp_path):
    t = np.linspace(0.0, 30.0, 301)
    speed = np.clip(t - 5.0, 0.0, None) * 0.8
    result = SimResult(time_s=t, speed_m_per_s=speed, wheel_speed_rad_per_s=speed / 0.3,
                       tractive_force_n=t * 0.0,
                       slip=np.full_like(t, 0.01), engine_speed_rad_per_s=np.full_like(t, 200.0),
                       gear=np.where(t < 15.0, 1, 2), distance_m=np.cumsum(speed) * 0.1,
                       acceleration_m_per_s2=np.gradient(speed, t))
    path = plot_demo(str(tmp_path / 'p.png'), result, t, speed * 1.01, title='synthetic')
    width, height = png_size(path)
    assert width > 800 and height > 600


def test_bad_options_are_one_line_and_exit_2(capsys, tmp_path):
    for argv, needle in ((['--duration', '-1'], '--duration = -1.0 s is out of range'),
                         (['--real-time-factor', 'nan'], '--real-time-factor = nan'),
                         (['--pedals', str(tmp_path / 'nope')], 'no such bag'),
                         (['--rate-hz', '7'], 'whole divisor of physics_rate_hz'),
                         (['--cycle', 'nosuchcycle'], 'nosuchcycle'),
                         (['--frobnicate'], 'unrecognized arguments')):
        assert main(argv + ['--out', str(tmp_path / 'o')]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith('demo: ') and err.count('\n') == 1 and needle in err, (argv, err)


def processes_in_domain(domain: int):
    """Pids of installed vehicle_longdyn executables running with this ROS_DOMAIN_ID."""
    pids = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as stream:
                cmdline = stream.read().replace(b'\0', b' ')
            with open(f'/proc/{entry}/environ', 'rb') as stream:
                environ = stream.read().split(b'\0')
        except OSError:
            continue
        if b'lib/vehicle_longdyn/' in cmdline and f'ROS_DOMAIN_ID={domain}'.encode() in environ:
            pids.append(int(entry))
    return pids


def test_demo_interrupted_stops_children_and_keeps_the_recording(ros_domain, tmp_path):
    out = tmp_path / 'demo'
    log_path = tmp_path / 'demo.log'
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), PYTHONUNBUFFERED='1')
    cmd = [sys.executable, '-m', 'vehicle_longdyn.demo', '--out', str(out),
           '--real-time-factor', '2']
    with open(log_path, 'w') as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                cwd=str(tmp_path))
    try:
        # wait (bounded) for the first status line past t = 0: sim and play are running
        status = re.compile(r't = +([0-9.]+) / 1800 s')
        for _ in range(int(RUN_TIMEOUT_S / 0.1)):
            seen = [float(t) for t in status.findall(log_path.read_text())]
            if (seen and seen[-1] > 0.0) or proc.poll() is not None:
                break
            try:
                proc.wait(timeout=0.1)
            except subprocess.TimeoutExpired:
                pass
        assert proc.poll() is None, log_path.read_text()
        assert len(processes_in_domain(ros_domain)) == 2, log_path.read_text()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60.0) == 130, log_path.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log_path.read_text()
    assert 'interrupted; writing what was recorded' in text, text
    assert processes_in_domain(ros_domain) == [], 'the demo left children running'
    assert bag_topics(out / 'outputs') == EXPECTED_TYPES
    png_size(out / 'demo.png')
