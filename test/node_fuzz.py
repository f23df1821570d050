"""Hostile inputs for the sim node (issue 14 item 4): value pools, the oracle, a flooder.

* :data:`FLOAT_POOL` / :func:`gear_pool`: NaN, +-inf, +-1e308, subnormals, -0.0, out-of-range
  and in-range values for the Float64 inputs, and every kind of Int8 gear.
* :func:`held_after`: the independent oracle of what the sim holds after a message (written
  from the documented contract, docs/interfaces.md: a non-finite value is dropped and the last
  valid one held, an out-of-range one clamped, a gear outside 0..n refused) and which
  diagnostics counter it bumps.
* ``python test/node_fuzz.py flood --rate HZ --duration S --seed N``: publishes on all four
  inputs at ``HZ`` messages per second each, values that leave the vehicle's inputs as they
  are (non-finite throttle, brake and grade; subnormal grade; refused gears), so a probe can
  measure the input-to-output latency of its own throttle steps through the flood.  Prints
  one JSON line with what it sent when it stops (SIGINT or the duration).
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


def flood(rate_hz: float, duration_s: float, seed: int) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import Float64, Int8
    rng = random.Random(seed)
    rclpy.init()
    node = rclpy.create_node('flooder')
    pubs = {t: node.create_publisher(Int8 if t == 'gear' else Float64, '/' + t, 10)
            for t in TOPICS}
    msgs = {t: [(Int8 if t == 'gear' else Float64)(data=v) for v in FLOOD_VALUES[t]]
            for t in TOPICS}
    stop = {'now': False}
    signal.signal(signal.SIGTERM, lambda *a: stop.update(now=True))
    deadline = time.monotonic() + 30.0
    while not all(p.get_subscription_count() > 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print(json.dumps({'error': 'no subscriber within 30 s'}), flush=True)
            return 1
        time.sleep(0.05)
    sent = 0
    period = 1.0 / rate_hz
    start = time.monotonic()
    end = start + duration_s
    try:
        k = 0
        while not stop['now']:
            now = time.monotonic()
            if now >= end:
                break
            due = int((now - start) / period) + 1
            while k < due:
                for topic in TOPICS:
                    pubs[topic].publish(rng.choice(msgs[topic]))
                sent += len(TOPICS)
                k += 1
                if k % 64 == 0 and time.monotonic() >= end:
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    elapsed = time.monotonic() - start
    print(json.dumps({'sent': sent, 'elapsed_s': elapsed,
                      'rate_per_topic_hz': sent / len(TOPICS) / max(elapsed, 1e-9)}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    f = sub.add_parser('flood')
    f.add_argument('--rate', type=float, default=10000.0, help='messages/s on each input')
    f.add_argument('--duration', type=float, default=60.0)
    f.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    return flood(args.rate, args.duration, args.seed)


if __name__ == '__main__':
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    raise SystemExit(main())
