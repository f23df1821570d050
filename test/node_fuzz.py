"""Hostile inputs for the sim node (issue 14 item 4): value pools, the oracle, a flooder.

* :data:`FLOAT_POOL` / :func:`gear_pool`: NaN, +-inf, +-1e308, subnormals, -0.0, out-of-range
  and in-range values for the Float64 inputs, and every kind of Int8 gear.
* :func:`held_after`: the independent oracle of what the sim holds after a message (written
  from the documented contract, docs/interfaces.md: a non-finite value is dropped and the last
  valid one held, an out-of-range one clamped, a gear outside 0..n refused) and which
  diagnostics counter it bumps.
* ``python test/node_fuzz.py flood --rate HZ --duration S --seed N``: publishes on all four
  inputs at ``HZ`` messages per second each (``--processes`` 1, 2 or 4 publisher processes,
  preserialized messages published raw, in 1 ms bursts), values that leave the vehicle's
  inputs as they are (non-finite throttle, brake and grade; subnormal grade; refused gears),
  so a probe can
  measure the input-to-output latency of its own throttle steps through the flood.  Prints
  one JSON line with what it sent when it stops (SIGINT, SIGTERM or the duration):
  ``rate_per_topic_hz`` is the slowest input's rate.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import sys
import time

SUBNORMAL = 5e-324
FLOAT_POOL = (float('nan'), -float('nan'), float('inf'), -float('inf'), 1e308, -1e308,
              SUBNORMAL, -SUBNORMAL, 2.2250738585072014e-308, 0.0, -0.0, 1.0, 1.5, -0.5,
              1e10, -1e10, 0.25, 0.75)
FLOAT_TOPICS = ('throttle', 'brake', 'road_grade')
TOPICS = FLOAT_TOPICS + ('gear',)
MAX_ABS_GRADE = 1.0            # docs/interfaces.md: road_grade is clamped to +-1 (rise/run)
RANGES = {'throttle': (0.0, 1.0), 'brake': (0.0, 1.0),
          'road_grade': (-MAX_ABS_GRADE, MAX_ABS_GRADE)}


def gear_pool(n_gears: int):
    return (-128, -1, 0, 1, n_gears, n_gears + 1, 127) + tuple(range(1, n_gears + 1))


def random_value(rng: random.Random, topic: str, n_gears: int):
    if topic == 'gear':
        return rng.choice(gear_pool(n_gears))
    if rng.random() < 0.25:
        lo, hi = RANGES[topic]
        return rng.uniform(lo, hi)
    return rng.choice(FLOAT_POOL)


def held_after(topic: str, value, held, n_gears: int):
    """(the value the sim holds after ``value`` on ``topic``, the counter it bumps or None)."""
    if topic == 'gear':
        if 0 <= value <= n_gears:
            return value, None
        return held, 'inputs_refused'
    if not math.isfinite(value):
        return held, 'inputs_dropped'
    lo, hi = RANGES[topic]
    if value < lo:
        return lo, 'inputs_clamped'
    if value > hi:
        return hi, 'inputs_clamped'
    return value, None


# Flood values: none changes what the vehicle does (the probe's throttle steps stay visible).
FLOOD_VALUES = {'throttle': (float('nan'), float('inf'), -float('inf')),
                'brake': (float('nan'), -float('inf'), float('inf')),
                'road_grade': (float('nan'), float('inf'), SUBNORMAL, -SUBNORMAL, -0.0),
                'gear': (-128, -1, 127, 100)}


def _flood_topics(topics, rate_hz: float, duration_s: float, seed: int, report) -> None:
    """One flooder process: ``rate_hz`` messages/s on each of ``topics``, preserialized (CDR)
    and published raw, in bursts of :data:`BURST_S` (the process sleeps between bursts)."""
    import rclpy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64, Int8
    rclpy.init()
    node = rclpy.create_node('flooder_' + '_'.join(topics))
    outs = []
    for topic in topics:
        msg_type = Int8 if topic == 'gear' else Float64
        rng = random.Random(f'{seed}/{topic}')
        raws = [serialize_message(msg_type(data=v)) for v in FLOOD_VALUES[topic]]
        outs.append((node.create_publisher(msg_type, '/' + topic, 10).publish,
                     [raws[rng.randrange(len(raws))] for _ in range(997)]))  # cheap, random
    stop = {'now': False}
    signal.signal(signal.SIGTERM, lambda *a: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *a: stop.update(now=True))
    deadline = time.monotonic() + 30.0
    while not all(p.get_subscription_count() for p in node.publishers
                  if p.topic_name.lstrip('/') in topics):
        if time.monotonic() > deadline or stop['now']:
            report.put((topics, None, 0.0))
            return
        time.sleep(0.05)
    k = 0                       # messages sent on each topic
    total = int(duration_s * rate_hz)
    start = time.monotonic()
    while not stop['now'] and k < total:
        due = min(int((time.monotonic() - start) * rate_hz) + 1, total)
        while k < due:
            for publish, sequence in outs:
                publish(sequence[k % 997])
            k += 1
        wait = start + (k + BURST_S * rate_hz) / rate_hz - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)
    report.put((topics, k, time.monotonic() - start))
    node.destroy_node()
    rclpy.try_shutdown()


BURST_S = 0.001        # a flooder publishes what is due once per millisecond


def flood(rate_hz: float, duration_s: float, seed: int, processes: int = 4) -> int:
    """``rate_hz`` messages/s on each of the four inputs from ``processes`` processes (the
    inputs dealt out in turn): a Python process publishes about 20 k preserialized messages/s
    on a loaded 2-core machine, so a 10 kHz flood on four inputs needs four."""
    import multiprocessing
    ctx = multiprocessing.get_context('fork')      # this process never starts rclpy
    report = ctx.Queue()
    groups = [TOPICS[i::processes] for i in range(processes)]
    workers = [ctx.Process(target=_flood_topics, args=(g, rate_hz, duration_s, seed, report))
               for g in groups]
    for worker in workers:
        worker.start()

    def forward(signum, frame):
        for worker in workers:
            if worker.is_alive():
                os.kill(worker.pid, signal.SIGTERM)
    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    results = {}
    while len(results) < len(workers):
        try:
            topics, sent, elapsed = report.get(timeout=duration_s + 60.0)
        except Exception:          # noqa: BLE001 - queue.Empty: a worker died
            break
        results[topics] = (sent, elapsed)
    for worker in workers:
        worker.join(timeout=10.0)
        if worker.is_alive():
            worker.kill()
            worker.join()
    if len(results) < len(workers) or any(sent is None for sent, _ in results.values()):
        print(json.dumps({'error': 'a flooder found no subscriber within 30 s or died',
                          'results': {'/'.join(k): v for k, v in results.items()}}),
              flush=True)
        return 1
    rates = {t: sent / max(elapsed, 1e-9) for g, (sent, elapsed) in results.items() for t in g}
    print(json.dumps({'sent': sum(n * len(g) for g, (n, _) in results.items()),
                      'elapsed_s': max(e for _, e in results.values()), 'processes': processes,
                      'rate_per_topic_hz': min(rates.values()), 'rate_by_topic_hz': rates}),
          flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    f = sub.add_parser('flood')
    f.add_argument('--rate', type=float, default=10000.0, help='messages/s on each input')
    f.add_argument('--duration', type=float, default=60.0)
    f.add_argument('--seed', type=int, default=1)
    f.add_argument('--processes', type=int, choices=(1, 2, 4), default=4,
                   help='publisher processes (the four inputs dealt out among them)')
    args = parser.parse_args(argv)
    return flood(args.rate, args.duration, args.seed, args.processes)


if __name__ == '__main__':
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    raise SystemExit(main())
