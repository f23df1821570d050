"""SIGINT / SIGTERM at random moments of a coast-down (issue 14 item 5).

:func:`interrupt_trial` starts the installed ``coastdown`` against a running sim (namespace
``/car1``, as in test_coastdown_node_process.py), waits until it records, sends SIGINT or
SIGTERM after a random delay (or lets it finish when the delay is longer than the test) and
checks what is left: exit status 0, no traceback, a bag that passes every check of
test/bag_checks.py (the independent ``mcap`` reader), and markers and metadata that agree: every
run has ``start``, then ``end`` (status complete) or ``partial`` (status partial, the
interrupted one, always the last; only ``partial`` when it was interrupted before its coast
began).

``python test/coastdown_signals.py [--trials 50]`` (``make soak``) runs the trials against one
sim in its own ROS domain and prints one line per trial and a summary; exit 1 on any failure.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bag_checks import check_bag  # noqa: E402
from conftest import START_TIMEOUT_S, STOP_TIMEOUT_S  # noqa: E402

NS = '/car1'
MARKERS = f'{NS}/coastdown/run_marker'
METADATA = f'{NS}/coastdown/metadata'
SEDAN = os.path.join(os.path.dirname(HERE), 'config', 'sedan.yaml')
TRIAL_TIMEOUT_S = 300.0


def coastdown_cmd_args(bag):
    return ['-r', f'__ns:={NS}', '-p', 'use_sim_time:=true', '-p', f'output:={bag}',
            '-p', 'runs:=2', '-p', 'start_speed:=25.0', '-p', 'end_speed:=15.0',
            '-p', 'recover_speed:=14.0']


def interrupt_trial(start, bag, rng: random.Random, max_delay_s: float, reset=None) -> dict:
    """One trial (see the module docstring); returns what happened, raises on a failure."""
    from vehicle_longdyn.io.bags import read_bag, read_metadata
    if reset is not None:
        reset()
    cd = start('coastdown', ros_args=coastdown_cmd_args(bag))
    deadline = time.monotonic() + START_TIMEOUT_S
    while 'recording to' not in cd.output():
        assert cd.running(), cd.output()
        assert time.monotonic() < deadline, cd.output()
        time.sleep(0.02)
    delay_s = rng.uniform(0.0, max_delay_s)
    sig = rng.choice((signal.SIGINT, signal.SIGTERM))
    until = time.monotonic() + delay_s
    while cd.running() and time.monotonic() < until:
        time.sleep(0.01)
    signalled = cd.running()
    rc = cd.interrupt(sig) if signalled else cd.wait(TRIAL_TIMEOUT_S)
    out = cd.output()
    assert rc == 0, f'exit status {rc}:\n{out}'
    assert 'Traceback' not in out, out
    counts = check_bag(str(bag))
    meta = read_metadata(bag, METADATA)
    events = []
    if counts.get(MARKERS):
        events = [json.loads(t) for t in read_bag(bag, [MARKERS])[MARKERS].values]
    by_run = {}
    for e in events:
        by_run.setdefault(e['run'], []).append(e['event'])
    statuses = [r['status'] for r in meta['runs']]
    assert len(statuses) == len(by_run), (statuses, by_run)
    for record in meta['runs']:
        seq = by_run[record['run']]
        want = {'complete': ['start', 'end'], 'partial': ['start', 'partial']}[record['status']]
        if record['status'] == 'partial' and record['start_ns'] is None:
            want = ['partial']      # interrupted while preparing or accelerating for it
        assert seq == want, (record, seq)
    assert 'partial' not in statuses[:-1], statuses        # only the last can be interrupted
    if meta['ended_by'] == 'interrupted':
        assert signalled and not meta['complete']
    else:
        assert meta['ended_by'] == 'done' and meta['complete'], meta['ended_by']
    phase = ('done' if meta['complete'] else
             f'run {len(statuses)}' if statuses and statuses[-1] == 'partial' else
             f'after run {len(statuses)}' if statuses else 'before run 1')
    return {'delay_s': round(delay_s, 2), 'signal': signal.Signals(sig).name,
            'ended_by': meta['ended_by'], 'phase': phase, 'runs': statuses,
            'messages': sum(counts.values()), 'valid': True}


def sim_reset(ros):
    """A callable that resets the sim (its ~/reset service) through the harness ``ros``."""
    from std_srvs.srv import Trigger
    client = ros.node.create_client(Trigger, f'{NS}/sim/reset')

    def reset():     # the first call waits for the sim to start (its kernel may compile)
        assert ros.call(client, Trigger.Request(), timeout_s=START_TIMEOUT_S).success
    return reset


# ---------------------------------------------------------------------------- make soak
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=50)
    parser.add_argument('--max-delay', type=float, default=25.0,
                        help='the longest wall delay before the signal (about one test)')
    parser.add_argument('--seed', type=int, default=14)
    args = parser.parse_args(argv)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from conftest import claim_domain_id, Launcher, release_domain_id, RosHarness
    domain = claim_domain_id()
    workdir = tempfile.mkdtemp(prefix='coastdown_signals_')
    launch = Launcher(domain, workdir, stop_timeout_s=STOP_TIMEOUT_S)
    rng = random.Random(args.seed)
    failures, phases = [], {}
    ros = RosHarness(domain)
    try:
        params = os.path.join(workdir, 'fast.yaml')
        with open(params, 'w') as stream:
            stream.write('/**:\n  ros__parameters:\n    publish_clock: true\n'
                         '    real_time_factor: 8.0\n    rate_hz: 50.0\n'
                         '    environment:\n      wind_speed: 3.0\n')
        sim = launch('sim', params_files=[SEDAN, params], ros_args=['-r', f'__ns:={NS}'])
        print(f'coastdown signals: {args.trials} trials (ROS_DOMAIN_ID {domain}, logs in '
              f'{workdir})', flush=True)
        for k in range(args.trials):
            bag = os.path.join(workdir, f'cd{k:03d}')
            try:
                got = interrupt_trial(launch, bag, rng, args.max_delay, reset=sim_reset(ros))
                phases[got['phase']] = phases.get(got['phase'], 0) + 1
                print(f'  trial {k + 1:3d}: {json.dumps(got)}', flush=True)
            except AssertionError as exc:
                failures.append(f'trial {k + 1}: {" ".join(str(exc).split())[:500]}')
                print(f'  trial {k + 1:3d}: FAILED {failures[-1]}', flush=True)
            assert sim.running(), sim.output()
        print(f'coastdown signals: {args.trials - len(failures)} of {args.trials} trials left a '
              f'valid bag with the run in progress marked; moments: {json.dumps(phases)}',
              flush=True)
    finally:
        launch.stop_all()
        ros.close()
        release_domain_id(domain)
    return 1 if failures else 0


if __name__ == '__main__':
    raise SystemExit(main())
