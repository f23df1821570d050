"""Sensor models (issue 11 item 4): noise, bias, quantisation, latency, seeds, covariance.

The oracles are statistics computed here (sample mean and standard deviation against the
configured bias and noise, with bounds of several standard errors), the quantisation grid
by hand (a wheel-speed encoder of N counts per revolution) and tick arithmetic for the
latency. The node test runs the sim in lockstep in-process and compares what it publishes
against its own ground truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle_longdyn.interfaces import SENSED_OUTPUTS
from vehicle_longdyn.io.node_settings import SENSOR_SETTINGS
from vehicle_longdyn.io.parameter_set import ConfigError
from vehicle_longdyn.io.sensors import SensorModel, SensorSettings

RATE_HZ = 100.0
TICK_NS = 10_000_000


def settings(**flat):
    return SENSOR_SETTINGS.from_flat({f'sensors.{k.replace("__", ".")}': v
                                      for k, v in flat.items()})


def run(model, values, extras=None):
    """Feed one true value per tick to every output; the due samples per tick."""
    out = []
    for k, x in enumerate(values):
        out.append(model.sample(k * TICK_NS, {name: x for name in SENSED_OUTPUTS}, extras))
    return out


def test_defaults_are_ideal_sensors():
    model = SensorModel(SensorSettings(), RATE_HZ)
    assert model.ideal
    got = run(model, [1.5, -2.25, 1e300])
    for k, due in enumerate(got):
        assert set(due) == set(SENSED_OUTPUTS)
        for sample in due.values():
            assert sample.stamp_ns == k * TICK_NS and sample.value == sample.true
    assert [d['speed'].value for d in got] == [1.5, -2.25, 1e300]


def test_noise_and_bias_have_the_configured_statistics():
    n = 40000
    model = SensorModel(settings(speed__noise_std=0.2, speed__bias=0.05, seed=11), RATE_HZ)
    err = np.array([d['speed'].value - 12.0 for d in run(model, [12.0] * n)])
    # standard errors: mean 0.2 / sqrt(n) = 1e-3, std 0.2 / sqrt(2n) = 7e-4; 5 of each
    assert err.mean() == pytest.approx(0.05, abs=5e-3)
    assert err.std() == pytest.approx(0.2, abs=3.5e-3)
    # white: the lag-1 autocorrelation is within 5 / sqrt(n) of 0
    e = err - err.mean()
    assert abs(np.dot(e[1:], e[:-1]) / np.dot(e, e)) < 5.0 / math.sqrt(n)
    assert model.channels['speed'].variance == pytest.approx(0.04)


def test_seeded_reproducible_and_independent_per_output():
    a = run(SensorModel(settings(speed__noise_std=0.1, seed=3), RATE_HZ), [5.0] * 300)
    b = run(SensorModel(settings(speed__noise_std=0.1, seed=3), RATE_HZ), [5.0] * 300)
    c = run(SensorModel(settings(speed__noise_std=0.1, seed=4), RATE_HZ), [5.0] * 300)
    # another output made noisy too: the speed noise is the same sequence
    d = run(SensorModel(settings(speed__noise_std=0.1, slip__noise_std=0.01, seed=3),
                        RATE_HZ), [5.0] * 300)
    speed = [[t['speed'].value for t in r] for r in (a, b, c, d)]
    assert speed[0] == speed[1] == speed[3]
    assert speed[0] != speed[2]
    assert [t['slip'].value for t in d] != [5.0] * 300
    model = SensorModel(settings(speed__noise_std=0.1, seed=3), RATE_HZ)
    run(model, [5.0] * 123)
    model.reset()                                 # the same noise again from the start
    assert [t['speed'].value for t in run(model, [5.0] * 300)] == speed[0]


def test_wheel_encoder_quantisation():
    counts = 48                                   # counts per revolution, read every tick
    resolution = 2.0 * math.pi / (counts / RATE_HZ)
    model = SensorModel(settings(wheel_speed__resolution=resolution), RATE_HZ)
    true = np.linspace(0.0, 200.0 * resolution, 20001)      # 200 counts, 100 samples each
    got = np.array([d['wheel_speed'].value for d in run(model, true)])
    counted = got / resolution
    assert np.all(np.abs(counted - np.round(counted)) < 1e-9)     # whole counts per period
    assert np.max(np.abs(got - true)) <= resolution / 2 * (1 + 1e-12)
    # uniform error over a count: variance r^2 / 12 (the covariance the odometry gets)
    assert np.var(got - true) == pytest.approx(resolution ** 2 / 12.0, rel=0.02)
    assert model.channels['wheel_speed'].variance == pytest.approx(resolution ** 2 / 12.0)


def test_latency_delays_publication_and_keeps_the_true_time():
    model = SensorModel(settings(speed__latency_s=0.05), RATE_HZ)
    true = [float(k) for k in range(20)]
    got = run(model, true, extras={'speed': 'x'})
    for k, due in enumerate(got):
        assert due['tractive_force'].stamp_ns == k * TICK_NS        # no latency: at once
        if k < 5:
            assert 'speed' not in due                               # 5 ticks of 10 ms
        else:
            assert due['speed'].stamp_ns == (k - 5) * TICK_NS       # when it was true
            assert due['speed'].value == true[k - 5]
            assert due['speed'].extra == 'x'
    model = SensorModel(settings(speed__latency_s=0.013), RATE_HZ)
    assert model.rounded == [('sensors.speed.latency_s', 0.013, 0.01)]
    assert model.channels['speed'].delay_ticks == 1


def test_bad_sensor_parameter_is_one_line():
    for flat, fragment in (({'sensors.speed.noise_std': -1.0},
                            'sensors.speed.noise_std = -1.0 is invalid: allowed >= 0'),
                           ({'sensors.slip.latency_s': 11.0},
                            'sensors.slip.latency_s = 11.0 is invalid: allowed >= 0 and <= 10 s'),
                           ({'sensors.seed': -3}, 'sensors.seed = -3 is invalid')):
        with pytest.raises(ConfigError) as info:
            SENSOR_SETTINGS.from_flat(flat)
        assert '\n' not in str(info.value) and str(info.value).startswith(fragment)


# ---- the node -------------------------------------------------------------------------------
def _sim_overrides(extra):
    from rclpy.parameter import Parameter

    from conftest import config_path
    from vehicle_longdyn.io.config import read_params_file
    values = dict(read_params_file(config_path('sedan.yaml')))
    values.update({'publish_clock': True, 'lockstep': True, 'initial.gear': 1,
                   'input_timeout_s': 0.0}, **extra)
    out = []
    for name, value in values.items():
        if isinstance(value, list):
            out.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value]))
        else:
            out.append(Parameter(name, value=value))
    return out


def _drive(ros, extra, ticks=150):
    from geometry_msgs.msg import AccelStamped, TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Empty, Float64

    from vehicle_longdyn.nodes.sim import SimNode
    node = ros.add_node(SimNode(context=ros.context, parameter_overrides=_sim_overrides(extra)))
    rec = {'speed': ros.record(Float64, '/speed', 1000),
           'truth': ros.record(Float64, '/sim/ground_truth/speed', 1000),
           'truth_accel': ros.record(Float64, '/sim/ground_truth/acceleration', 1000),
           'velocity': ros.record(TwistStamped, '/velocity', 1000),
           'accel': ros.record(AccelStamped, '/accel', 1000),
           'wrench': ros.record(WrenchStamped, '/wrench', 1000),
           'odom': ros.record(Odometry, '/odom', 1000)}
    throttle = ros.publisher(Float64, '/throttle', 10)
    step = ros.publisher(Empty, '/step', 10)
    assert ros.spin_until(lambda: step.get_subscription_count() > 0
                          and throttle.get_subscription_count() > 0
                          and all(r_sub_ready(ros, n) for n in ('/velocity', '/odom')), 20.0)
    throttle.publish(Float64(data=0.6))
    # the throttle in the sim's hands before the first step (what the first tick would take;
    # a fixed 0.1 s wait assumed it had arrived by then)
    assert ros.spin_until(lambda: node._inputs.take() >= 0 and node._throttle == 0.6, 20.0)
    for k in range(1, ticks + 1):
        step.publish(Empty())
        assert ros.spin_until(lambda: len(rec['truth'].messages) >= k, 20.0), k
    ros.spin_for(0.2)
    ros.executor.remove_node(node)
    node.destroy_node()
    return rec


def r_sub_ready(ros, topic):
    return ros.node.count_publishers(topic) > 0


def _stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_node_publishes_sensed_outputs_stamped_when_true(ros):
    extra = {'sensors.speed.noise_std': 0.05, 'sensors.speed.latency_s': 0.05,
             'sensors.speed.bias': 0.2, 'sensors.seed': 5,
             'sensors.acceleration.resolution': 0.1,
             'sensors.tractive_force.latency_s': 0.02}
    ticks = 150
    rec = _drive(ros, extra, ticks)
    truth = [m.data for m in rec['truth'].messages]
    assert len(truth) == ticks and max(truth) > 1.0          # it drove; one truth per tick
    # latency 5 ticks: 145 velocity messages, stamped 5 ticks before they were published
    vel = rec['velocity'].messages
    assert len(vel) == ticks - 5 and len(rec['speed'].messages) == ticks - 5
    assert [_stamp_ns(m) for m in vel] == [k * 10_000_000 for k in range(1, ticks - 4)]
    # the value is the truth of its stamp plus bias and noise
    err = np.array([m.twist.linear.x for m in vel]) - np.array(truth[:ticks - 5]) - 0.2
    assert abs(err.mean()) < 5 * 0.05 / math.sqrt(err.size)
    assert err.std() == pytest.approx(0.05, rel=0.25)
    assert [m.data for m in rec['speed'].messages] == [m.twist.linear.x for m in vel]
    odom = rec['odom'].messages
    assert [_stamp_ns(m) for m in odom] == [_stamp_ns(m) for m in vel]
    assert odom[-1].twist.covariance[0] == pytest.approx(0.05 ** 2)
    assert all(m.twist.twist.linear.x == v.twist.linear.x for m, v in zip(odom, vel))
    assert odom[-1].pose.pose.position.x > 0.0
    # acceleration on a 0.1 m/s^2 grid, published at once; tractive force 2 ticks late
    acc = rec['accel'].messages
    assert len(acc) == ticks
    for m, t in zip(acc, rec['truth_accel'].messages):
        assert abs(m.accel.linear.x - t.data) <= 0.05 + 1e-12
        assert abs(m.accel.linear.x / 0.1 - round(m.accel.linear.x / 0.1)) < 1e-9
    assert len(rec['wrench'].messages) == ticks - 2
    assert _stamp_ns(rec['wrench'].messages[0]) == 10_000_000
    assert rec['wrench'].messages[0].header.frame_id == 'base_link'


def test_node_sensor_noise_is_reproducible_from_the_seed(ros):
    extra = {'sensors.speed.noise_std': 0.1, 'sensors.seed': 9}
    first = [m.twist.linear.x for m in _drive(ros, extra, 60)['velocity'].messages]
    for topic in ('/speed', '/sim/ground_truth/speed', '/sim/ground_truth/acceleration',
                  '/velocity', '/accel', '/wrench', '/odom'):
        ros.node.destroy_subscription(next(s for s in ros.node.subscriptions
                                           if s.topic_name == topic))
    again = [m.twist.linear.x for m in _drive(ros, extra, 60)['velocity'].messages]
    assert len(first) == 60 and first == again
