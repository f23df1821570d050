"""Kernel fuzzing (issue 14 item 4): random valid configs and random inputs, checked.

A config is drawn field by field from the parameter spec itself (``physics/params.py``
metadata), so a new parameter is fuzzed as soon as it is declared. Every scalar is one of: its
lower bound, its upper bound (an open ``> 0`` bound gives the smallest positive float,
5e-324; another open bound the next float inside), a uniform or a log-uniform value in the
range. The cross-field rules (idle <= launch < max rpm, increasing tables, one value per
gear, ...) are met by construction; whatever the config constructor still refuses counts as
refused at load time, which is allowed: a config that LOADS must run.

Every group is drawn, the maps (BSFC, motor efficiency, OCV) with breakpoints that cover
what the load-time checks require (idle..max rpm, the torque envelope, SOC 0..1) and values
anywhere in their ranges.

Each loaded config runs a random pedal cycle (segments of random length with throttle, brake,
gear and grade anywhere in their ranges) through :func:`simulate` with an output row per
physics step, and :func:`check_run` asserts:

* nothing raised, every output and energy term finite;
* the speed within the power bound: with ``P`` the most power the source can deliver (ICE:
  highest positive torque of the curve x max speed; motor: max_power), ``E0`` the initial
  kinetic + rotational energy and ``a`` the largest external push per mass (gravity on the
  steepest grade + the wind's drag at standstill), ``|v(t)| <= sqrt(2 (E0 + P t) / m) + a t``
  (comparison with ``d(v^2/2)/dt <= P/m + a |v|``; tyres, brakes, rolling and the driveline
  only dissipate);
* the tyre force within the grip: slip tyres ``|F_x| <= sum over axles n max D(F_z)`` for any
  tyre load up to the whole weight (MF ``D = (a1 Fz^2 + a2 Fz) mu``, brush ``mu_brush Fz mu``),
  with the margin the linearised step allows (``FORCE_MARGIN``); at rest and held, plus the
  static rolling resistance ``f0 m g`` that holds the car with the tyres (the stick band);
* the energy balance ``stored - stored_0 = source - losses`` closed to ``ENERGY_TOL``.

Run as a script for the soak: ``python test/kernel_fuzz.py [--configs N] [--steps N]``.
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import sys
import time
import traceback
from dataclasses import fields

import numpy as np
from hypothesis import HealthCheck, settings, strategies as st

from vehicle_longdyn.physics import params as P
from vehicle_longdyn.physics.actuators import DELAY_CAPACITY
from vehicle_longdyn.physics.model import simulate
from vehicle_longdyn.physics.records import MAX_ABS_GRADE, PedalCycle

TINY = 5e-324                 # the smallest positive float (a subnormal)
ENERGY_TOL = 1e-6             # relative residual of the energy balance
FORCE_MARGIN = 1.05           # linearised tyre force over the step vs the tyre's peak
RPM = 2.0 * math.pi / 60.0
FUZZ_SETTINGS = dict(deadline=None, database=None, print_blob=False,
                     suppress_health_check=list(HealthCheck))


# ---- values from the spec -----------------------------------------------------------------
def edges(meta):
    """The two bound values a field can take: the bound, or the nearest float inside it."""
    lo, hi = float(meta['lo']), float(meta['hi'])
    lo_v = math.nextafter(lo, math.inf) if meta['lo_open'] else lo
    hi_v = math.nextafter(hi, -math.inf) if meta['hi_open'] else hi
    return lo_v, hi_v


def bounded(meta, integer=False):
    """A value in the field's range; each bound (or its nearest inside float) drawn often."""
    lo_v, hi_v = edges(meta)
    if integer:
        return st.integers(int(math.ceil(lo_v)), int(math.floor(hi_v)))
    inner = [st.floats(lo_v, hi_v, allow_nan=False, allow_infinity=False)]
    if lo_v > 0.0:
        inner.append(st.floats(math.log(lo_v), math.log(hi_v)).map(
            lambda x: min(max(math.exp(x), lo_v), hi_v)))
    elif hi_v > 0.0:
        top = math.log10(hi_v)
        inner.append(st.floats(min(-300.0, top - 1.0), top).map(lambda x: min(10.0 ** x, hi_v)))
    return st.one_of(st.just(lo_v), st.just(hi_v), *inner)


def _meta(cls, name):
    return next(f.metadata for f in fields(cls) if f.name == name)


def increasing(meta, n, min_step=0.0):
    """``n`` strictly increasing values in the field's range (bounds included), at least
    ``min_step`` apart (a value closer to the one before moves up to exactly that)."""
    lo_v, hi_v = edges(meta)

    def make(xs):
        xs = sorted(set(xs))
        for i in range(1, len(xs)):
            xs[i] = max(xs[i], xs[i - 1] + min_step)
        return tuple(xs) if len(xs) == n and xs[-1] <= hi_v else None
    return st.lists(bounded(meta), min_size=n, max_size=n).map(make).filter(
        lambda x: x is not None)


@st.composite
def group(draw, cls, special):
    """One parameter group: every field drawn from its spec unless ``special`` draws it."""
    kwargs = {}
    for f in fields(cls):
        if f.name in special:
            continue
        meta = f.metadata
        if meta.get('choices'):
            kwargs[f.name] = draw(st.sampled_from(meta['choices']))
        elif isinstance(f.default, bool):
            kwargs[f.name] = draw(st.booleans())
        elif isinstance(f.default, tuple) or meta['lo'] is None:
            continue          # sequences and unbounded fields are drawn by ``special``
        else:
            kwargs[f.name] = draw(bounded(meta, integer=isinstance(f.default, int)))
    for name, strategy in special.items():
        kwargs[name] = draw(strategy)
    return kwargs


@st.composite
def configs(draw):
    """A random config dict of groups (not yet constructed: see :func:`build`)."""
    n = draw(st.integers(1, 8))
    ratio = bounded(_meta(P.Gearbox, 'ratios'))
    eff = bounded(_meta(P.Driveline, 'efficiency_gearbox'))
    out = {'powertrain_type': draw(st.sampled_from(P.sources.NAMES))}
    vehicle = draw(group(P.Vehicle, {
        'tyres_per_axle': st.tuples(st.integers(1, 8), st.integers(1, 8)).map(
            lambda t: (float(t[0]), float(t[1])))}))
    rpm_meta = dict(lo=0.0, hi=1.0, lo_open=False, hi_open=False)
    # idle <= launch < max: three fractions of the max_rpm range, sorted
    eng_max = draw(bounded(_meta(P.Engine, 'max_rpm')))
    idle_hi = min(_meta(P.Engine, 'idle_rpm')['hi'], eng_max)
    idle = draw(st.one_of(st.just(0.0), st.just(idle_hi), bounded(rpm_meta).map(
        lambda x: x * idle_hi))) if idle_hi > 0 else 0.0
    idle = min(idle, math.nextafter(eng_max, 0.0))
    launch = idle + draw(bounded(rpm_meta)) * (min(eng_max, 10000.0) - idle)
    launch = min(launch, math.nextafter(eng_max, 0.0))
    wot = {}
    if draw(st.booleans()):
        n_pts = draw(st.integers(2, 6))
        wot['wot_speeds_rpm'] = draw(increasing(_meta(P.Engine, 'wot_speeds_rpm'), n_pts,
                                                P.WOT_MIN_STEP_RPM))
        torque = bounded(_meta(P.Engine, 'wot_torques_nm'))
        wot['wot_torques_nm'] = tuple(draw(st.lists(torque, min_size=n_pts, max_size=n_pts)))
    else:
        # polynomial in rpm, highest power first: torque within the table's range up to max_rpm
        deg = draw(st.integers(0, 3))
        peak = draw(bounded(_meta(P.Engine, 'wot_torques_nm')))
        wot['wot_torque_poly'] = tuple(
            draw(st.floats(-1.0, 1.0)) * abs(peak) / max(eng_max, 1.0) ** k
            for k in range(deg, 0, -1)) + (peak,)
    pt_map = {}
    if draw(st.booleans()):
        nt, ns = draw(st.integers(2, 4)), draw(st.integers(2, 4))
        pt_map = dict(
            map_throttles=draw(increasing(_meta(P.Engine, 'map_throttles'), nt)),
            map_speeds_rpm=draw(increasing(_meta(P.Engine, 'map_speeds_rpm'), ns)),
            map_torques_nm=tuple(draw(st.lists(bounded(_meta(P.Engine, 'map_torques_nm')),
                                               min_size=nt * ns, max_size=nt * ns))))
    engine = draw(group(P.Engine, dict(max_rpm=st.just(eng_max), idle_rpm=st.just(idle),
                                       launch_rpm=st.just(launch),
                                       **{k: st.just(v) for k, v in {**wot, **pt_map}.items()})))
    if engine['part_throttle'] == 'map' and not pt_map:
        engine['part_throttle'] = 'linear'
    up = draw(bounded(_meta(P.Gearbox, 'upshift_rpm')))
    gearbox = draw(group(P.Gearbox, dict(
        ratios=st.lists(ratio, min_size=n, max_size=n).map(tuple),
        shift_time_s=st.one_of(st.just(1), st.just(max(n - 1, 1))).flatmap(
            lambda k: st.lists(bounded(_meta(P.Gearbox, 'shift_time_s')), min_size=k,
                               max_size=k).map(tuple)),
        upshift_rpm=st.just(up),
        downshift_rpm=bounded(dict(lo=0.0, hi=up, lo_open=False, hi_open=up > 0.0)) if up > 0
        else st.just(0.0))))
    if gearbox['mode'] == 'auto' and not gearbox['downshift_rpm'] < up:
        gearbox['mode'] = 'manual'
    per_gear = {}
    for f in fields(P.Driveline):
        if isinstance(f.default, tuple):
            m = eff if f.name == 'efficiency_gearbox' else bounded(f.metadata)
            per_gear[f.name] = st.one_of(st.just(1), st.just(n)).flatmap(
                lambda k, m=m: st.lists(m, min_size=k, max_size=k).map(tuple))
    driveline = draw(group(P.Driveline, per_gear))
    out.update(vehicle=vehicle, engine=engine, gearbox=gearbox, driveline=driveline)
    if engine.get('fuel_model') == 'bsfc_map':
        engine.update(draw(bsfc_map(engine)))
    for name, cls in (('rolling_resistance', P.RollingResistance),
                      ('environment', P.Environment), ('road', P.Road), ('motor', P.Motor),
                      ('wheels', P.Wheels), ('tyre', P.Tyre), ('brakes', P.Brakes),
                      ('road_load', P.RoadLoad), ('electrical', P.Electrical)):
        out[name] = draw(group(cls, {}))
    if out['motor'].get('loss_model') == 'map':
        out['motor'].update(draw(efficiency_map(out['motor'])))
    out['battery'] = draw(battery())
    out['initial'] = draw(group(P.Initial, dict(gear=st.integers(0, n))))
    node_meta = _meta(P.Simulation, 'physics_rate_hz')
    out['physics_rate_hz'] = draw(bounded(node_meta))
    # dead times within what the delay line holds at this rate (longer ones are refused)
    longest = (DELAY_CAPACITY - 1) / out['physics_rate_hz']
    for name, key in (('engine', 'torque_dead_time_s'), ('motor', 'torque_dead_time_s'),
                      ('brakes', 'dead_time_s')):
        out[name][key] = min(out[name][key], longest)
    return out


def _covering(meta, n, lo_need, hi_need):
    """``n`` >= 2 increasing breakpoints in the field's range whose ends cover
    ``lo_need .. hi_need`` (the first at or below, the last at or above; each end drawn
    exactly at the need, at the field's bound, or between)."""
    lo_v, hi_v = edges(meta)
    lo_need, hi_need = max(lo_need, lo_v), min(hi_need, hi_v)
    first = st.one_of(st.just(lo_need), st.just(lo_v), st.floats(lo_v, lo_need))
    last = st.one_of(st.just(hi_need), st.just(hi_v), st.floats(hi_need, hi_v))
    inner = st.lists(st.floats(0.0, 1.0), min_size=n - 2, max_size=n - 2)

    def make(parts):
        a, b, mid = parts
        xs = [a] + [a + f * (b - a) for f in sorted(mid)] + [b]
        xs = sorted(set(xs))
        return tuple(xs) if len(xs) == n else None
    return st.tuples(first, last, inner).map(make).filter(lambda x: x is not None)


def _wot_max_nm(engine):
    if engine.get('wot_torque_poly'):
        rpm = np.linspace(0.0, engine['max_rpm'], 4001)
        return float(np.polyval(engine['wot_torque_poly'], rpm).max())
    return max(engine['wot_torques_nm'])


@st.composite
def bsfc_map(draw, engine):
    """A BSFC map (engine.bsfc_*) covering idle..max rpm and torques up to full load."""
    ns, nt = draw(st.integers(2, 4)), draw(st.integers(2, 4))
    speeds = draw(_covering(_meta(P.Engine, 'bsfc_speeds_rpm'), ns, engine['idle_rpm'],
                            engine['max_rpm']))
    t_meta = dict(_meta(P.Engine, 'bsfc_torques_nm'), lo_open=True)
    torques = draw(_covering(t_meta, nt, edges(t_meta)[0], max(_wot_max_nm(engine), 1.0)))
    values = draw(st.lists(bounded(dict(_meta(P.Engine, 'bsfc_g_per_kwh'), lo_open=True)),
                           min_size=ns * nt, max_size=ns * nt))
    return dict(bsfc_speeds_rpm=speeds, bsfc_torques_nm=torques, bsfc_g_per_kwh=tuple(values))


@st.composite
def efficiency_map(draw, motor):
    """A motor efficiency map covering 0..max rpm and the torque envelope (both quadrants
    with regeneration)."""
    ns, nt = draw(st.integers(2, 4)), draw(st.integers(2, 4))
    speeds = draw(_covering(_meta(P.Motor, 'efficiency_speeds_rpm'), ns, 0.0,
                            motor['max_rpm']))
    low = -motor['max_torque_nm'] if motor['regen'] else 0.0
    torques = draw(_covering(_meta(P.Motor, 'efficiency_torques_nm'), nt, low,
                             motor['max_torque_nm']))
    values = draw(st.lists(bounded(_meta(P.Motor, 'efficiency')),
                           min_size=ns * nt, max_size=ns * nt))
    return dict(efficiency_speeds_rpm=speeds, efficiency_torques_nm=torques,
                efficiency=tuple(values))


@st.composite
def battery(draw):
    """The battery group with an OCV curve (2-6 increasing SOC breakpoints, 0..1) and
    soc_min < soc_max."""
    n = draw(st.integers(2, 6))
    soc = draw(increasing(_meta(P.Battery, 'ocv_soc'), n))
    volts = draw(st.lists(bounded(_meta(P.Battery, 'ocv_v')), min_size=n,
                          max_size=n))
    out = draw(group(P.Battery, dict(ocv_soc=st.just(soc), ocv_v=st.just(tuple(volts)))))
    lo, hi = sorted((out['soc_min'], out['soc_max']))
    if lo == hi:
        lo, hi = 0.0, 1.0
    out['soc_min'], out['soc_max'] = lo, hi
    return out


GROUP_CLASSES = dict(vehicle=P.Vehicle, rolling_resistance=P.RollingResistance,
                     environment=P.Environment, road=P.Road, engine=P.Engine, motor=P.Motor,
                     gearbox=P.Gearbox, driveline=P.Driveline, wheels=P.Wheels, tyre=P.Tyre,
                     brakes=P.Brakes, initial=P.Initial, road_load=P.RoadLoad,
                     electrical=P.Electrical, battery=P.Battery)


def build(raw):
    """Config dict -> VehicleConfig; a ParameterError here is a refusal at load time."""
    kwargs = {name: GROUP_CLASSES[name](**raw[name]) for name in GROUP_CLASSES}
    return P.VehicleConfig(powertrain_type=raw['powertrain_type'], **kwargs)


@st.composite
def cycles(draw, n_gears, rate_hz, n_steps):
    """Random pedal segments covering ``n_steps`` physics steps (times on the step grid)."""
    k = draw(st.integers(1, 12))
    cuts = sorted(set(draw(st.lists(st.integers(1, max(n_steps - 1, 1)), min_size=k - 1,
                                    max_size=k - 1))))
    starts = [0] + cuts
    unit = st.one_of(st.just(0.0), st.just(1.0), st.floats(0.0, 1.0))
    grade = st.one_of(st.just(-MAX_ABS_GRADE), st.just(MAX_ABS_GRADE), st.just(0.0),
                      st.floats(-MAX_ABS_GRADE, MAX_ABS_GRADE))
    rows = [(draw(unit), draw(unit), draw(st.integers(0, n_gears)), draw(grade))
            for _ in starts]
    time_s = np.array([i / rate_hz for i in starts] + [n_steps / rate_hz])
    rows.append(rows[-1])
    thr, brk, gear, grd = (np.array(c) for c in zip(*rows))
    return PedalCycle(time_s=time_s, throttle=thr, brake=brk, gear=gear, road_grade=grd)


# ---- the physics bounds (from the config, by hand) ------------------------------------------
def _source_power_w(c):
    if c.powertrain_type != 'ice':
        return c.motor.max_power_w
    eng = c.engine
    if eng.wot_torque_poly:
        rpm = np.linspace(0.0, eng.max_rpm, 4001)
        t_max = float(np.polyval(eng.wot_torque_poly, rpm).max())
    else:
        t_max = max(eng.wot_torques_nm)
    if eng.part_throttle == 'map':
        t_max = max(t_max, max(eng.map_torques_nm))
    return max(t_max, 0.0) * eng.max_rpm * RPM


def _push_per_mass(c):
    env, veh = c.environment, c.vehicle
    theta = math.atan(MAX_ABS_GRADE)
    # a tail wind pushes at most c w^2 (at standstill); c = 1/2 rho Cd A, or F2
    w = env.wind_speed_m_per_s
    f2 = c.road_load_f2_n_per_m2_per_s2
    drag = f2 * w * w
    rl = c.road_load
    if rl.mode == 'coefficients' and rl.f1_n_per_m_per_s < 0.0:
        # (F0 + F1 v) cos(theta) + F2 (v - w)|v - w| with F1 < 0 (the rolling part turns with
        # the grade, k = cos(theta) from cos(theta_max) to 1): below w at least
        # k (F0 + F1 w) - F2 w^2, above it at least its vertex value
        # k (F0 + F1 w) - k^2 F1^2 / (4 F2); concave in k, so least at one of its ends
        f0, f1 = rl.f0_n, rl.f1_n_per_m_per_s
        push = 0.0
        for k in (math.cos(theta), 1.0):
            vertex = (k * f1) ** 2 / (4.0 * f2) if f2 > 0.0 else math.inf
            push = max(push, drag - k * (f0 + f1 * w), vertex - k * (f0 + f1 * w))
        drag = push
    return env.gravity_m_per_s2 * math.sin(theta) + drag / veh.mass_kg


def initial_energy_j(c):
    """Kinetic + rotational energy at the start (an upper bound: wheel inertia floor 1e-3)."""
    v0, r = c.initial.speed_m_per_s, c.vehicle.wheel_radius_m
    j_wheels = max(c.wheels.front_axle_inertia_kg_m2, 1e-3) \
        + max(c.wheels.rear_axle_inertia_kg_m2, 1e-3)
    j_wheels += c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2
    if c.powertrain_type == 'ice':
        n = c.overall_ratio(c.initial.gear) if c.initial.gear else 0.0
        we = max(c.engine.idle_rpm, c.engine.launch_rpm) * RPM + n * v0 / r
        j_src = c.engine.inertia_kg_m2
    else:
        n = c.overall_ratio(c.initial.gear) if c.initial.gear else 0.0
        we, j_src = n * v0 / r, c.motor.inertia_kg_m2
    return 0.5 * c.vehicle.mass_kg * v0 ** 2 + 0.5 * j_wheels * (v0 / r) ** 2 \
        + 0.5 * j_src * we ** 2


def speed_bound(c, t):
    """``|v(t)|`` no source of this power and no push of this size can exceed, m/s."""
    m = c.vehicle.mass_kg
    t = np.asarray(t, dtype=float)
    return np.sqrt(2.0 * (initial_energy_j(c) + _source_power_w(c) * t) / m) \
        + _push_per_mass(c) * t


def _max_d_per_tyre(c, fz_max):
    t = c.tyre
    if t.model == 'brush':
        return t.brush_mu * fz_max * c.road.friction_scale
    # D(Fz) = a1 Fz^2 + a2 Fz (kN) on [0, fz_max]: ends and vertex
    zk = fz_max / 1000.0
    cand = [0.0, zk]
    if t.mf_a1 != 0.0 and 0.0 < -t.mf_a2 / (2 * t.mf_a1) < zk:
        cand.append(-t.mf_a2 / (2 * t.mf_a1))
    return max(max(t.mf_a1 * z * z + t.mf_a2 * z for z in cand), 0.0) * c.road.friction_scale


def force_bound(c):
    """Largest ground force of all tyres of a slip model, N (None for the rigid tyre)."""
    if c.tyre.model == 'rigid':
        return None
    w = c.vehicle.mass_kg * c.environment.gravity_m_per_s2
    total = 0.0
    for n in c.vehicle.tyres_per_axle:
        total += n * _max_d_per_tyre(c, w / n)
    return FORCE_MARGIN * total


def stored_energy_level_j(c, res):
    """The largest kinetic + rotational energy the run held, J (an upper bound).

    The balance is a difference of stored energies, so it cannot close better than the
    round-off of the largest of them: a wheel of 158 kg m^2 at 3000 rad/s holds 7e8 J, and
    2,000 steps of its speed at double precision move that by ~1e-4 J.
    """
    j_wheels = c.wheels.front_axle_inertia_kg_m2 + c.wheels.rear_axle_inertia_kg_m2
    src = c.engine.inertia_kg_m2 if c.powertrain_type == 'ice' else c.motor.inertia_kg_m2
    w2 = np.maximum(res.front_wheel_speed_rad_per_s ** 2, res.rear_wheel_speed_rad_per_s ** 2)
    level = 0.5 * c.vehicle.mass_kg * res.speed_m_per_s ** 2 + 0.5 * j_wheels * w2 \
        + 0.5 * c.gearbox.output_inertia_kg_m2 * c.gearbox.final_drive ** 2 * w2 \
        + 0.5 * src * res.engine_speed_rad_per_s ** 2
    return float(level.max())


def energy_residual(e, level_j=0.0):
    """Relative residual of ``stored - stored_0 = source - losses``: over the sum of the
    terms, or the largest stored energy (:func:`stored_energy_level_j`) if that is larger."""
    losses = sum(e[k] for k in ('driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero',
                                'stop'))
    scale = max(sum(abs(v) for v in e.values()), level_j, 1.0)
    return abs(e['stored'] - (e['source'] - losses)) / scale


class FuzzFailure(AssertionError):
    """One run broke a rule; the message names the rule and the figures."""


def check_run(c, cycle, rate_hz):
    """Run ``cycle`` on config ``c`` and assert the rules; returns the number of steps."""
    try:
        res = simulate(c, cycle, physics_rate_hz=rate_hz, output_rate_hz=rate_hz)
    except Exception as exc:           # noqa: B902 - any exception is the finding
        raise FuzzFailure(f'raised {type(exc).__name__}: {exc}') from exc
    for name, value in vars(res).items():
        if isinstance(value, np.ndarray) and value.dtype.kind == 'f':
            bad = np.flatnonzero(~np.isfinite(value))
            if bad.size:
                raise FuzzFailure(f'{name} not finite at row {bad[0]} (t = {res.time_s[bad[0]]})')
    for name, value in res.energy.items():
        if not math.isfinite(value):
            raise FuzzFailure(f'energy {name} = {value}')
    vmax = speed_bound(c, res.time_s) * (1.0 + 1e-9) + 1e-9
    over = np.flatnonzero(np.abs(res.speed_m_per_s) > vmax)
    if over.size:
        i = over[0]
        raise FuzzFailure(f'speed {res.speed_m_per_s[i]:.6g} m/s above the power bound '
                          f'{vmax[i]:.6g} '
                          f'at t = {res.time_s[i]:g} s')
    fmax = force_bound(c)
    if fmax is not None:
        # at rest and held, the force that holds the car is the tyres' and the static
        # rolling resistance's (the Karnopp band, at most f0 m g): both count there
        held = (res.speed_m_per_s == 0.0) & (res.front_wheel_speed_rad_per_s == 0.0) & \
            (res.rear_wheel_speed_rad_per_s == 0.0)
        fmax = fmax \
            + held * (c.rolling_resistance.f0 * c.vehicle.mass_kg * c.environment.gravity_m_per_s2)
        over = np.flatnonzero(np.abs(res.tractive_force_n) > fmax * (1.0 + 1e-9) + 1e-6)
        if over.size:
            i = over[0]
            raise FuzzFailure(f'tyre force {res.tractive_force_n[i]:.6g} N above the grip '
                              f'bound {fmax[i]:.6g} N at t = {res.time_s[i]:g} s')
    resid = energy_residual(res.energy, stored_energy_level_j(c, res))
    if not resid <= ENERGY_TOL:
        raise FuzzFailure(f'energy balance residual {resid:.3g} > {ENERGY_TOL:g}')
    return len(res.time_s) - 1


def describe(raw):
    """A one-line summary of a config dict for a failure report."""
    keys = ('vehicle.mass_kg', 'tyre.model', 'tyre.mf_c', 'road.friction_scale',
            'motor.max_power_w', 'physics_rate_hz', 'initial.speed_m_per_s')
    out = [f"type={raw['powertrain_type']}"]
    for k in keys:
        g, _, f = k.partition('.')
        out.append(f'{k}={raw[g][f]!r}' if f else f'{k}={raw[g]!r}')
    return ' '.join(out)


@st.composite
def cases(draw, n_steps):
    """(config dict, pedal cycle, rate): the unit one fuzz example runs."""
    raw = draw(configs())
    rate = raw['physics_rate_hz']
    n = len(raw['gearbox']['ratios'])
    return raw, draw(cycles(n, rate, n_steps)), rate


class Tally:
    """Counts of the soak: drawn, refused at load, run, steps, failures by first word."""

    def __init__(self, progress_every=0):
        self.drawn = self.refused = self.run = self.steps = 0
        self.failures = {}
        self.examples = {}
        self.raws = {}
        self.cases = []
        self.progress_every = progress_every
        self.t0 = time.perf_counter()

    def one(self, case):
        raw, cycle, rate = case
        self.drawn += 1
        if self.progress_every and self.drawn % self.progress_every == 0:
            print(f'  {self.drawn} drawn, {self.refused} refused, {self.run} ran, '
                  f'{sum(self.failures.values())} failed, {self.steps:,} steps, '
                  f'{time.perf_counter() - self.t0:.0f} s', flush=True)
        try:
            c = build(raw)
        except P.ParameterError:
            self.refused += 1
            return
        try:
            self.steps += check_run(c, cycle, rate)
            self.run += 1
        except FuzzFailure as exc:
            key = str(exc).split(' ')[0:2]
            key = ' '.join(key)
            self.failures[key] = self.failures.get(key, 0) + 1
            self.examples.setdefault(key, f'{exc} | {describe(raw)}')
            self.raws.setdefault(key, (raw, cycle, rate))
            self.cases.append((str(exc), raw, cycle, rate))


def soak(n_configs, n_steps, seed=0, progress_every=0):
    """The big run: ``n_configs`` drawn configs of ``n_steps`` steps each (a progress line
    every ``progress_every`` configs)."""
    from hypothesis import given
    tally = Tally(progress_every)

    @settings(max_examples=n_configs, derandomize=seed == 0, **FUZZ_SETTINGS)
    @given(cases(n_steps))
    def run(case):
        tally.one(case)

    run()
    return tally


def main(argv=None):
    ap = argparse.ArgumentParser(description='Kernel fuzz soak (issue 14 item 4)')
    ap.add_argument('--configs', type=int, default=2500)
    ap.add_argument('--steps', type=int, default=5000, help='physics steps per config')
    ap.add_argument('--progress', type=int, default=250,
                    help='a progress line every N configs (0: none)')
    ap.add_argument('--save', metavar='FILE',
                    help='pickle every failing case (message, config dict, cycle, rate) to '
                         'FILE, to re-run with check_run(build(raw), cycle, rate)')
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        tally = soak(args.configs, args.steps, progress_every=args.progress)
    except Exception:
        traceback.print_exc()
        return 1
    dt = time.perf_counter() - t0
    print(f'kernel fuzz: {tally.drawn} configs drawn, {tally.refused} refused at load, '
          f'{tally.run} ran clean, {sum(tally.failures.values())} failed; '
          f'{tally.steps:,} physics steps in {dt:.0f} s')
    for key, count in sorted(tally.failures.items(), key=lambda kv: -kv[1]):
        print(f'  {count:5d} x {tally.examples[key]}')
    if args.save and tally.failures:
        os.makedirs(os.path.dirname(os.path.abspath(args.save)), exist_ok=True)
        with open(args.save, 'wb') as stream:
            pickle.dump(tally.cases, stream)
        print(f'  {len(tally.cases)} failing cases saved to {args.save}')
    return 1 if tally.failures else 0


if __name__ == '__main__':
    sys.exit(main())
