"""The sim's energy outputs: ``fuel_rate``, ``battery_power``, ``battery_soc`` and the
cumulative fuel in /diagnostics (issue 12).

In process, in lockstep: the probe holds a throttle and steps the node one tick at a time.
Oracles: a Simulator run offline with the same inputs (the node publishes exactly the physics'
numbers, nothing is lost or resampled), the rectangle sum of the published fuel rate and
battery power over the ticks (independent of the fuel and battery code), and the petrol
density of EN 228 (0.7475 kg/L) written here by hand for the litres.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from std_msgs.msg import Empty, Float64

from conftest import config_path
from vehicle_longdyn.io.config import config_from_flat, load_config, read_params_file
from vehicle_longdyn.nodes.sim import SimNode
from vehicle_longdyn.physics.model import Simulator

TICKS = 150                  # 1.5 s at 100 Hz
THROTTLE = 0.6
OUTPUT_PERIOD_S = 0.01
ENERGY = ('/fuel_rate', '/battery_power', '/battery_soc')


def overrides(name):
    flat = read_params_file(config_path(name))
    flat.update({'publish_clock': True, 'lockstep': True, 'input_timeout_s': 0.0,
                 'initial.gear': 1})
    out = []
    for key, value in flat.items():
        if isinstance(value, list):
            out.append(Parameter(key, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value]))
        else:
            out.append(Parameter(key, value=value))
    return out


def drive(ros, name):
    """Step the node TICKS ticks at THROTTLE; the recorded energy topics and diagnostics."""
    node = ros.add_node(SimNode(context=ros.context, parameter_overrides=overrides(name)))
    rec = {topic: ros.record(Float64, topic, 1000) for topic in ENERGY + ('/speed',)}
    diag = ros.record(DiagnosticArray, '/diagnostics', 100)
    throttle = ros.publisher(Float64, '/throttle', 10)
    step = ros.publisher(Empty, '/step', 10)
    ros.publish_until_matched(throttle, Float64(data=THROTTLE))
    assert ros.spin_until(lambda: step.get_subscription_count() > 0
                          and all(r.messages == [] for r in rec.values()), 20.0)
    # the throttle in the sim's hands before the first step (what the first tick would take;
    # a fixed wait assumed it arrives within 0.2 s)
    assert ros.spin_until(lambda: node._inputs.take() >= 0 and node._throttle == THROTTLE,
                          20.0)
    for k in range(1, TICKS + 1):
        step.publish(Empty())
        assert ros.spin_until(lambda: all(len(r.messages) >= k for r in rec.values()), 20.0), k
    final_s = TICKS * OUTPUT_PERIOD_S

    def final_report():
        return [s for m in diag.messages for s in m.status if s.name == '/sim'
                and abs(float(dict((kv.key, kv.value) for kv in s.values)['sim_time_s'])
                        - final_s) < 1e-9]
    assert ros.spin_until(lambda: final_report(), 20.0)
    values = {kv.key: kv.value for kv in final_report()[-1].values}
    series = {topic: [m.data for m in r.messages] for topic, r in rec.items()}
    return series, values


def offline(name):
    config = config_from_flat({'initial.gear': 1}, load_config(config_path(name)))
    sim = Simulator(config, physics_rate_hz=config.simulation.physics_rate_hz)
    states = []
    for _ in range(TICKS):
        sim.advance(10, THROTTLE, 0.0, 1, 0.0)
        states.append(sim.state)
    return config, states


def test_electric_car_publishes_battery_power_and_soc(ros):
    series, values = drive(ros, 'ev.yaml')
    config, states = offline('ev.yaml')
    assert series['/battery_power'] == [s.battery_power_w for s in states]
    assert series['/battery_soc'] == [s.battery_soc for s in states]
    assert series['/speed'] == [s.speed_m_per_s for s in states]
    assert series['/fuel_rate'] == [0.0] * TICKS, 'an electric car burns no fuel'
    assert float(values['fuel_g']) == 0.0 and float(values['fuel_l']) == 0.0
    # diagnostic values are text with 6 significant digits
    assert abs(float(values['battery_soc']) - series['/battery_soc'][-1]) < 1e-6
    power = series['/battery_power']
    assert min(power) > 1e3 and power[-1] > 15e3, 'driving at 60 % throttle draws kW'
    assert power[-1] > power[0]
    # SOC is energy-based: the drop times the capacity is the chemical energy drawn, the
    # terminal energy plus the I^2 R loss (R = 0.08 ohm at ~360 V: about 1 %)
    drawn_j = (0.9 - series['/battery_soc'][-1]) * 75.0 * 3.6e6
    terminal_j = sum(power) * OUTPUT_PERIOD_S
    assert terminal_j < drawn_j < 1.05 * terminal_j, (terminal_j, drawn_j)


def test_engine_car_publishes_fuel_rate_and_cumulative_fuel(ros):
    series, values = drive(ros, 'sedan.yaml')
    config, states = offline('sedan.yaml')
    assert series['/fuel_rate'] == [s.fuel_rate_g_per_s for s in states]
    assert series['/battery_power'] == [0.0] * TICKS
    assert series['/battery_soc'] == [0.0] * TICKS, 'no traction battery'
    rate = series['/fuel_rate']
    assert min(rate) > 0.5, 'a 2 L engine at 60 % throttle burns more than 0.5 g/s'
    fuel_g = float(values['fuel_g'])
    assert abs(fuel_g - states[-1].fuel_g) <= 1e-5 * fuel_g     # 6 significant digits
    # the published rate is the flow at the end of each tick: its sum brackets the total
    # within the change of the rate over one tick
    approx = sum(rate) * OUTPUT_PERIOD_S
    assert abs(fuel_g - approx) < 0.05 * approx, (fuel_g, approx)
    assert abs(float(values['fuel_l']) - states[-1].fuel_g / 747.5) <= 1e-5 * fuel_g / 747.5
