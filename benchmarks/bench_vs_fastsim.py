"""Side by side with NREL FASTSim 3.1.0 (issues 12 and 13): speed and energies.

For FASTSim's ``2012_Ford_Fusion`` and ``2022_Renault_Zoe_ZE50_R135`` vehicle resources on its
UDDS and HWFET cycle resources:

* the vehicle's road-load data (mass, drag coefficient x frontal area, rolling resistance
  coefficient, wheel inertia and radius, axle split, transmission efficiency) is mapped into a
  config of this package with FASTSim's constants (air density 1.1728 kg/m^3, g = 9.80 m/s^2).
  What FASTSim does not have (an engine torque curve and a gearbox, a motor envelope) comes
  from the vehicle's published data, given in :data:`VEHICLES`;
* FASTSim's ``SimDrive.walk()`` (construction excluded), this package's
  ``vehicle_longdyn.drive_cycle(config, cycle)`` as a user calls it (the public API, compiled
  path: the driver model closed loop on the simulator, the result rows at the output rate;
  no physics rate given, so steps of up to 100 ms refined to 1 kHz at events) and the same at
  the fixed 1 kHz reference are timed alternately, A B C A B C, median of ``--repeat``
  (>= 7) each; the mass is perturbed by a few ppm on every call and each result is checked to
  move, so nothing can be cached between calls; the accuracy criteria of issue 13 (trace RMS,
  positive tractive energy, shift times, peak slip) of the timed run against the fixed
  1 kHz run are printed next to the times;
* the energies are printed side by side: positive tractive energy at the wheels, aero and
  rolling, and the source side where the package has it (fuel, battery).

Braking of the Zoe: FASTSim regenerates first (up to the motor's power) and leaves the rest to
the friction brakes; that is this package's ``motor.regen_blending: series`` (with all friction
braking on the driven axle), so the comparison config uses it and the 5 % battery goal is
judged on it.  The package's default, ``pedal`` (the brake pedal asks the motor for its share
of the driven wheels' brake torque, the friction brakes take the rest, the vehicle's brake
bias), recovers less: its battery energy is printed too (a second driver run), as what the
default costs and by how much it misses FASTSim's figure, not as a goal.

Positive tractive energy, both sides, is FASTSim's definition: per 1 s step of the cycle, the
power the wheels must deliver to the vehicle body and the wheels' rotation, ``P = dE_kin/dt
+ P_aero + P_roll + P_grade`` (wheel inertia included), summed where positive.  This package
books its energies at 1 kHz; they are differenced on the same 1 s grid.  Tyre slip losses
(which FASTSim does not model) are printed on their own line.

The process CPU time of the same calls is printed too (median): FASTSim's is its quiet wall
time on a loaded machine, so the CPU ratio is the figure to read when others share the cores.

Run: python benchmarks/bench_vs_fastsim.py [--repeat 7] [--vehicle fusion|zoe] [--cycle ...]
[--energy-only] (one call per side, no timing: the energy comparison alone)
Prints figures, asserts nothing about time.  Exit status 1 if a result did not move with the
mass (a cache would be measured, not the model).
"""

import argparse
import os
import pathlib
import statistics
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import vehicle_longdyn as vl  # noqa: E402
from vehicle_longdyn.driver import DriverParams  # noqa: E402
from vehicle_longdyn.physics.model import Simulator  # noqa: E402

try:
    import fastsim  # noqa: E402
except ImportError:  # pragma: no cover - the benchmark requirement is missing
    sys.exit('bench_vs_fastsim: fastsim is not installed: pip install -r '
             'benchmarks/requirements.txt (fastsim==3.1.0)')

RHO_FASTSIM_KG_PER_M3 = 1.1728   # FASTSim's default air density (its air_properties)
G_FASTSIM_M_PER_S2 = 9.80        # FASTSim's uc::ACC_GRAV as used in its road-load powers
MASS_STEP = 2e-6                 # relative mass perturbation per call
J_TO_MJ = 1e-6
J_TO_KWH = 1.0 / 3.6e6

# What FASTSim does not describe, from the makers' published data (approximate):
# 2012 Fusion 2.5 L Duratec I4: 130 kW at 6000 rpm, 233 N m at 4500 rpm; 6F35 six-speed
# automatic (ratios 4.58/2.96/1.91/1.45/1.00/0.75, final drive 3.39).
# 2022 Zoe R135: 100 kW, 245 N m synchronous motor, 11 300 rpm, single reduction 9.32.
VEHICLES = {
    'fusion': {
        'resource': '2012_Ford_Fusion.yaml',
        'flat': {
            'powertrain.type': 'ice',
            'engine.wot_speeds_rpm': [1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0,
                                      4500.0, 5000.0, 5500.0, 6000.0, 6500.0],
            'engine.wot_torques': [160.0, 182.0, 198.0, 208.0, 215.0, 222.0, 228.0, 233.0,
                                   230.0, 220.0, 207.7, 188.0],
            'engine.idle_rpm': 700.0,
            'engine.max_rpm': 6500.0,
            'engine.launch_rpm': 1200.0,
            'engine.inertia': 0.15,
            'engine.part_throttle': 'linear',
            'engine.friction_k0': 12.0,
            'engine.friction_k1': 0.04,
            'gearbox.ratios': [4.58, 2.96, 1.91, 1.45, 1.0, 0.75],
            'gearbox.final_drive': 3.39,
            'gearbox.mode': 'auto',
            'gearbox.upshift_rpm': 2600.0,
            'gearbox.downshift_rpm': 1200.0,
            'gearbox.shift_time': [0.2],
            'gearbox.output_inertia': 0.0,
        },
    },
    'zoe': {
        'resource': '2022_Renault_Zoe_ZE50_R135.yaml',
        'flat': {
            'powertrain.type': 'electric',
            'engine.wot_torque_poly': [0.0],
            'engine.idle_rpm': 0.0,
            'engine.launch_rpm': 0.0,
            'motor.max_torque': 245.0,
            'motor.max_power': 100000.0,
            'motor.max_rpm': 11300.0,
            'motor.inertia': 0.04,
            'motor.regen': True,
            'motor.regen_blending': 'series',     # FASTSim regenerates first, friction after
            'gearbox.ratios': [1.0],
            'gearbox.final_drive': 9.32,
            'gearbox.mode': 'auto',
            'gearbox.shift_time': [0.0],
            'gearbox.upshift_rpm': 20000.0,
            'gearbox.downshift_rpm': 0.0,
            'gearbox.output_inertia': 0.0,
            # all friction braking on the driven axle, so regeneration can take all of it,
            # as FASTSim's regeneration (up to the motor's power) does
            'brakes.front_bias': 1.0,
        },
    },
}
CYCLES = ('udds', 'hwfet')
PETROL_LHV_J_PER_KG = 44.3e6     # the package's petrol (IPCC 2006), for the imported curves
ZOE_BATTERY = {
    # Renault Zoe ZE50: 96 cells in series (NMC), about 352 V nominal; OCV of an NMC cell
    # (3.0 V empty .. 4.15 V full) times 96; pack resistance about 0.1 ohm
    'battery.ocv_soc': [0.0, 0.1, 0.5, 0.9, 1.0],
    'battery.ocv_v': [288.0, 336.0, 355.0, 384.0, 398.0],
    'battery.resistance_ohm': 0.1,
    'battery.max_discharge_current_a': 400.0,
    'battery.max_charge_current_a': 250.0,
    'battery.initial_soc': 0.9,
}


def _interp_curve(interp):
    """(x, y) of a FASTSim 1-D linear interpolator as exported by ``to_dict``."""
    data = interp['data']
    return (np.asarray(data['grid'][0]['data'], dtype=float),
            np.asarray(data['values']['data'], dtype=float))


def fastsim_engine_as_map(pt, idle_rpm, wot_rpm, wot_nm):
    """FASTSim's engine efficiency against the fraction of its maximum power, written as a
    BSFC map over speed x torque (the same efficiency at every speed for one power)."""
    frac, eff = _interp_curve(pt['fc']['eff_interp_from_pwr_out'])
    p_max = float(pt['fc']['pwr_out_max_watts'])
    speeds = np.array([idle_rpm] + list(np.arange(1000.0, wot_rpm[-1] + 1.0, 250.0)))
    torques = np.array([0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 40.0]
                       + list(np.arange(50.0, max(wot_nm) + 10.0, 10.0)))
    w = speeds[:, None] * 2.0 * np.pi / 60.0
    power = torques[None, :] * w
    eta = np.interp(np.minimum(power / p_max, frac[-1]), frac, eff)
    bsfc = 3.6e9 / (eta * PETROL_LHV_J_PER_KG)          # g/kWh = 3.6e6 J/kWh / (eta LHV) 1e3
    return {
        'engine.fuel_model': 'bsfc_map', 'engine.fuel_type': 'petrol',
        'engine.bsfc_speeds_rpm': speeds.tolist(), 'engine.bsfc_torques_nm': torques.tolist(),
        'engine.bsfc_g_per_kwh': bsfc.ravel().tolist(),
    }


def fastsim_idle_fuel_g_per_s(pt, aux_w):
    """What FASTSim burns with the engine on and only the accessories to drive."""
    frac, eff = _interp_curve(pt['fc']['eff_interp_from_pwr_out'])
    p_max = float(pt['fc']['pwr_out_max_watts'])
    return aux_w / float(np.interp(aux_w / p_max, frac, eff)) / PETROL_LHV_J_PER_KG * 1e3


def fastsim_motor_as_map(pt, max_torque_nm, max_rpm):
    """FASTSim 3.1.0's motor: efficiency against the fraction of its maximum output power
    when motoring; when generating it takes the curve's first value (a negative power
    fraction is clipped to 0), so 0.84 for the Zoe. Written as a speed x torque map."""
    frac, eff = _interp_curve(pt['em']['eff_interp_achieved'])
    p_max = float(pt['em']['pwr_out_max_watts'])
    speeds = np.arange(0.0, max_rpm + 250.0, 250.0)
    pos = np.array([1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0]
                   + list(np.arange(50.0, max_torque_nm, 10.0)) + [max_torque_nm])
    torques = np.concatenate([-pos[::-1], [0.0], pos])
    w = speeds[:, None] * 2.0 * np.pi / 60.0
    power = torques[None, :] * w
    eta = np.where(power > 0.0, np.interp(np.minimum(power / p_max, frac[-1]), frac, eff),
                   eff[0])
    return {
        'motor.loss_model': 'map', 'motor.efficiency_speeds_rpm': speeds.tolist(),
        'motor.efficiency_torques_nm': torques.tolist(), 'motor.efficiency': eta.ravel().tolist(),
    }


def fusion_speed_torque_map():
    """A speed x torque BSFC map for the Fusion's 2.5 L (what this package's configs carry):
    the Willans-type model of ``config/sedan.yaml``'s map scaled to 2.5 L."""
    from vehicle_longdyn.physics.fuel import FUELS
    speeds = [700.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0, 4500.0, 5000.0,
              5500.0, 6000.0, 6500.0]
    torques = [10.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0, 175.0, 200.0, 235.0]
    wot = VEHICLES['fusion']['flat']
    bsfc, idle = willans_bsfc_map(2.5, speeds, torques, wot['engine.wot_speeds_rpm'],
                                  wot['engine.wot_torques'], FUELS['petrol'].lhv_j_per_kg)
    return {
        'engine.fuel_model': 'bsfc_map', 'engine.fuel_type': 'petrol',
        'engine.bsfc_speeds_rpm': speeds, 'engine.bsfc_torques_nm': torques,
        'engine.bsfc_g_per_kwh': bsfc, 'engine.fuel_cutoff_rpm': 1100.0,
        'engine.idle_fuel_g_per_s': idle,
    }


def willans_bsfc_map(displacement_l, speeds_rpm, torques_nm, wot_rpm, wot_nm, lhv_j_per_kg,
                     eta_i=0.39):
    """BSFC (g/kWh, row-major) and idle flow (g/s) of a spark-ignition engine from a
    Willans-type model: fuel power = (BMEP + FMEP + PMEP) V_d n / 120 / eta_i with
    FMEP = 1.0 + 0.04 (n/1000)^2 bar, pumping PMEP = 0.8 (1 - load) bar, eta_i falling
    0.025 x 1000/n at low speed and by up to 21 % with full-load enrichment above 85 % load."""
    vd = displacement_l * 1e-3
    out = []
    for n in speeds_rpm:
        t_wot = float(np.interp(n, wot_rpm, wot_nm))
        for t in torques_nm:
            bmep = t * 4.0 * np.pi / vd / 1e5
            load = min(t / t_wot, 1.2)
            fmep = 1.0 + 0.04 * (n / 1000.0) ** 2
            pmep = 0.8 * max(1.0 - load, 0.0)
            eta = eta_i - 0.025 * 1000.0 / n
            if load > 0.85:
                eta *= 1.0 - 0.6 * (load - 0.85)
            p_fuel = (bmep + fmep + pmep) * 1e5 * vd * n / 120.0 / eta
            out.append(round(p_fuel / lhv_j_per_kg * 1e3 / (t * n * np.pi / 30.0 / 1e3)
                             * 3600.0, 1))
    n = speeds_rpm[0]
    idle = (1.0 + 0.04 * (n / 1000.0) ** 2 + 0.8) * 1e5 * vd * n / 120.0 \
        / (eta_i - 0.025 * 1000.0 / n) / lhv_j_per_kg * 1e3
    return out, idle


# ---- FASTSim side --------------------------------------------------------------------------
def fastsim_vehicle_dict(resource):
    veh = fastsim.Vehicle.from_resource(resource)
    return veh.to_dict()


def powertrain_of(vdict):
    (kind, pt), = vdict['pt_type'].items()
    return kind, pt


def fastsim_sim(vdict, cycle_resource, mass_kg):
    """A constructed SimDrive with the vehicle mass set (construction is not timed)."""
    d = dict(vdict)
    d['mass_kilograms'] = mass_kg
    veh = fastsim.Vehicle.from_dict(d)
    cyc = fastsim.Cycle.from_resource(cycle_resource)
    return fastsim.SimDrive(veh, cyc)


def fastsim_energies(sd):
    """Energies (J) and distance (m) from a walked SimDrive's history."""
    df = sd.to_dataframe()

    def hist(key):
        return np.asarray(df['veh.history.' + key], dtype=float)

    t = hist('time_seconds')
    dt = np.diff(t, prepend=t[0])
    p_tr = hist('pwr_tractive_watts')
    out = {
        'distance_m': hist('dist_meters')[-1],
        'tractive_pos': float(np.sum(np.maximum(p_tr, 0.0) * dt)),
        'aero': float(np.sum(hist('pwr_drag_watts') * dt)),
        'rolling': float(np.sum(hist('pwr_rr_watts') * dt)),
        'wheel_inertia_pos': float(np.sum(np.maximum(hist('pwr_whl_inertia_watts'), 0) * dt)),
        'aux': float(np.sum(hist('pwr_aux_watts') * dt)),
        'cyc_met': bool(np.all(hist('cyc_met') > 0.5)),
    }
    cols = set(df.columns)
    fuel = 'veh.pt_type.Conv.fc.history.energy_fuel_joules'
    if fuel in cols:
        out['fuel'] = float(np.asarray(df[fuel])[-1])
        out['engine_out'] = float(np.asarray(
            df['veh.pt_type.Conv.fc.history.energy_prop_joules'])[-1]
            + np.asarray(df['veh.pt_type.Conv.fc.history.energy_aux_joules'])[-1])
    chem = 'veh.pt_type.BEV.res.history.energy_out_chemical_joules'
    if chem in cols:
        out['battery_chemical'] = float(np.asarray(df[chem])[-1])
        out['battery_electrical'] = float(np.asarray(
            df['veh.pt_type.BEV.res.history.energy_out_electrical_joules'])[-1])
        out['motor_loss'] = float(np.asarray(
            df['veh.pt_type.BEV.em.history.energy_loss_joules'])[-1])
    return out


# ---- this package's side -------------------------------------------------------------------
def package_flat(name, vdict):
    """Map FASTSim's vehicle data into this package's dotted parameters."""
    ch = vdict['chassis']
    kind, pt = powertrain_of(vdict)
    n_wheels = int(ch['num_wheels'])
    j_axle = ch['wheel_inertia_kilogram_square_meters'] * n_wheels / 2.0
    drive = ch['drive_type']
    frac = ch['drive_axle_weight_frac']
    eta_tx = float(pt['transmission']['eff_interp'])
    flat = {
        'vehicle.mass': float(vdict['mass_kilograms']),
        'vehicle.wheel_radius': ch['wheel_radius_meters'],
        'vehicle.wheelbase': ch['wheel_base_meters'],
        'vehicle.cg_height': ch['cg_height_meters'],
        'vehicle.front_axle_load_fraction': frac if drive == 'FWD' else 1.0 - frac,
        'vehicle.driven_axle': {'FWD': 'front', 'RWD': 'rear'}.get(drive, 'all'),
        'vehicle.drag_coefficient': ch['drag_coef'],
        'vehicle.frontal_area': ch['frontal_area_square_meters'],
        'rolling_resistance.f0': ch['wheel_rr_coef'],
        'rolling_resistance.f1': 0.0,
        'environment.air_density': RHO_FASTSIM_KG_PER_M3,
        'environment.gravity': G_FASTSIM_M_PER_S2,
        'wheels.front_axle_inertia': j_axle,
        'wheels.rear_axle_inertia': j_axle,
        'driveline.efficiency_gearbox': [eta_tx],
        'driveline.efficiency_final_drive': 1.0,
        'driveline.efficiency_other': 1.0,
        'driveline.efficiency_reverse': eta_tx,
        'tyre.model': 'magic_formula',
        'brakes.max_torque': 8000.0,
        'electrical.aux_power_w': float(vdict['pwr_aux_base_watts']),
        'rate_hz': 100.0,
        'physics_rate_hz': 1000.0,
    }
    flat.update(VEHICLES[name]['flat'])
    if kind == 'Conv':
        wot = VEHICLES[name]['flat']
        flat.update(fastsim_engine_as_map(pt, wot['engine.idle_rpm'],
                                          wot['engine.wot_speeds_rpm'],
                                          wot['engine.wot_torques']))
        flat['engine.fuel_cutoff_rpm'] = 0.0       # FASTSim keeps fuelling the accessories
        flat['engine.idle_fuel_g_per_s'] = fastsim_idle_fuel_g_per_s(
            pt, float(vdict['pwr_aux_base_watts']))
        flat['electrical.alternator_efficiency'] = float(pt.get('alt_eff', 1.0))
    elif kind == 'BEV':
        flat.update(fastsim_motor_as_map(pt, flat['motor.max_torque'], flat['motor.max_rpm']))
        flat.update(ZOE_BATTERY)
        flat['battery.capacity_kwh'] = float(pt['res']['energy_capacity_joules']) * J_TO_KWH
        flat['battery.soc_min'] = float(pt['res']['min_soc'])
        flat['battery.soc_max'] = float(pt['res']['max_soc'])
    return flat


def package_config(flat, mass_kg):
    flat = dict(flat)
    flat['vehicle.mass'] = mass_kg
    return vl.config_from_flat(flat)


def package_energies(config, result, params):
    """Replay the driver's pedals (same physics) and difference the energy terms per 1 s."""
    pedals = result.pedals
    per = int(round(params.physics_rate_hz / params.control_rate_hz))
    per_second = int(round(params.control_rate_hz))
    sim = Simulator(config, physics_rate_hz=params.physics_rate_hz)
    m = config.vehicle.mass_kg
    jf, jr = config.wheels.front_axle_inertia_kg_m2, config.wheels.rear_axle_inertia_kg_m2

    def demand_side(sim):
        st = sim.state
        e = sim.energy()
        kin = 0.5 * m * st.speed_m_per_s ** 2 + 0.5 * jf * st.front_wheel_speed_rad_per_s ** 2 \
            + 0.5 * jr * st.rear_wheel_speed_rad_per_s ** 2
        return kin + e['rolling'] + e['aero'], e

    prev, _ = demand_side(sim)
    e_pos = 0.0
    n = len(pedals.time_s) - 1
    for k in range(n):
        sim.advance(per, pedals.throttle[k], pedals.brake[k], int(pedals.gear[k]),
                    pedals.road_grade[k])
        if (k + 1) % per_second == 0 or k == n - 1:
            cur, _ = demand_side(sim)
            e_pos += max(cur - prev, 0.0)
            prev = cur
    e = sim.energy()
    st = sim.state
    if abs(st.speed_m_per_s - result.speed_m_per_s[-1]) > 1e-9:
        raise RuntimeError('replaying the pedal cycle did not reproduce the driver run')
    out = {'distance_m': st.distance_m, 'tractive_pos': e_pos, 'aero': e['aero'],
           'rolling': e['rolling'], 'tyre_slip': e['tyre']}
    if e.get('fuel'):
        out['fuel'] = e['fuel']
    if e.get('battery'):
        out['battery_chemical'] = e['battery']
    return out


# ---- timing --------------------------------------------------------------------------------
def measure(name, cycle, repeat, params, energy_only=False):
    res_name = VEHICLES[name]['resource']
    vdict = fastsim_vehicle_dict(res_name)
    m0 = float(vdict['mass_kilograms'])
    flat = package_flat(name, vdict)
    fs_cycle = fastsim.Cycle.from_resource(cycle + '.csv').to_dict()
    t_cyc = np.asarray(fs_cycle['time_seconds'], dtype=float)
    v_cyc = np.asarray(fs_cycle['speed_meters_per_second'], dtype=float)
    # warm both (FASTSim's first call and this package's compiled-kernel load)
    fastsim_sim(vdict, cycle + '.csv', m0).walk()
    vl.drive_cycle(package_config(flat, m0), (t_cyc[:30], v_cyc[:30]))
    vl.drive_cycle(package_config(flat, m0), (t_cyc[:30], v_cyc[:30]), params=params)
    fs_times, pk_times, fixed_times = [], [], []
    fs_cpu, pk_cpu = [], []
    prev = None
    moved = True
    sd = res = cfg = run = fixed = None
    for k in range(1 if energy_only else repeat):
        # A B C A B C: FASTSim, drive_cycle as a user calls it (no physics rate: refined
        # steps), drive_cycle at the fixed 1 kHz reference; a new mass every call
        mass = m0 * (1.0 + MASS_STEP * (k + 1))
        sd = fastsim_sim(vdict, cycle + '.csv', mass)
        t0, c0 = time.perf_counter(), time.process_time()
        sd.walk()
        fs_times.append(time.perf_counter() - t0)
        fs_cpu.append(time.process_time() - c0)
        cfg = package_config(flat, mass)
        t0, c0 = time.perf_counter(), time.process_time()
        run = vl.drive_cycle(cfg, (t_cyc, v_cyc))
        pk_times.append(time.perf_counter() - t0)
        pk_cpu.append(time.process_time() - c0)
        t0 = time.perf_counter()
        fixed = vl.drive_cycle(cfg, (t_cyc, v_cyc), params=params)
        fixed_times.append(time.perf_counter() - t0)
        res = fixed.drive
        vals = (sd.to_dict()['veh']['state']['energy_tractive_joules'],
                run.result.energy['source'], fixed.result.energy['source'])
        if prev is not None and any(a == b for a, b in zip(vals, prev)):
            moved = False
        prev = vals
    fs_e = fastsim_energies(sd)
    pk_e = package_energies(cfg, res, params)
    if 'fuel' in fs_e:
        # the same pedals with the engine map a config of this package carries (speed x
        # torque): fuel does not change the motion, so the trace is the same
        own = dict(flat, **fusion_speed_torque_map())
        pk_e['fuel_own_map'] = package_energies(package_config(own, cfg.vehicle.mass_kg), res,
                                                params).get('fuel')
    if 'battery_chemical' in fs_e:
        # the package's default blending, with the vehicle's own brake bias (the Zoe's
        # front-biased 0.65 default): the driver runs again, as braking changes the motion
        pedal = dict(flat, **{'motor.regen_blending': 'pedal', 'brakes.front_bias': 0.65})
        pcfg = package_config(pedal, cfg.vehicle.mass_kg)
        prun = vl.drive_cycle(pcfg, (t_cyc, v_cyc), params=params)
        pk_e['battery_pedal'] = package_energies(pcfg, prun.drive, params).get(
            'battery_chemical')
    return {
        'fs_s': statistics.median(fs_times), 'pk_s': statistics.median(pk_times),
        'fs_cpu_s': statistics.median(fs_cpu), 'pk_cpu_s': statistics.median(pk_cpu),
        'fixed_s': statistics.median(fixed_times), 'criteria': accuracy(run, fixed),
        'fs': fs_e, 'pk': pk_e, 'moved': moved, 'report': res.report,
        'fs_cycle_m': float(np.sum(np.diff(t_cyc) * 0.5 * (v_cyc[1:] + v_cyc[:-1]))),
        'steps': run.drive.kernel_steps if run is not None else {},
        'fixed_steps': fixed.drive.kernel_steps.get('fine', 0) if fixed is not None else 0,
    }


def _positive_tractive_j(result):
    p = np.maximum(result['tractive_force_n'] * result['speed_m_per_s'], 0.0)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(result['time_s'])))


def _shift_times(result):
    return result['time_s'][np.flatnonzero(np.diff(result['gear']) != 0) + 1]


def accuracy(run, fixed):
    """The issue's accuracy criteria of the timed run against the fixed 1 kHz run."""
    a, b = _shift_times(fixed.result), _shift_times(run.result)
    shift = float(np.max(np.abs(a - b))) if a.size == b.size and a.size else float('inf')
    return {
        'rms_kmh': abs(run.trace.rms_error_m_per_s - fixed.trace.rms_error_m_per_s) * 3.6,
        'tractive_pct': abs(pct(_positive_tractive_j(run.result),
                                _positive_tractive_j(fixed.result))),
        'shift_s': shift, 'shifts': int(a.size),
        'slip': (float(np.max(np.abs(run.result['slip']))),
                 float(np.max(np.abs(fixed.result['slip'])))),
    }


def pct(a, b):
    if b == 0.0:
        return float('nan')
    return 100.0 * (a - b) / b


def print_energies(name, cycle, r):
    fs, pk = r['fs'], r['pk']
    print(f'  energies, {name} {cycle} (MJ)       FASTSim   package    diff %')
    rows = [('positive tractive at wheels', 'tractive_pos'), ('aero', 'aero'),
            ('rolling', 'rolling')]
    for label, key in rows:
        a, b = pk[key], fs[key]
        print(f'    {label:<30}{b * J_TO_MJ:>9.4f}{a * J_TO_MJ:>10.4f}{pct(a, b):>+10.3f}')
    print(f'    {"distance (km)":<30}{fs["distance_m"] / 1e3:>9.4f}'
          f'{pk["distance_m"] / 1e3:>10.4f}{pct(pk["distance_m"], fs["distance_m"]):>+10.3f}')
    print(f'    {"tyre slip loss (package only)":<30}{"-":>9}{pk["tyre_slip"] * J_TO_MJ:>10.4f}')
    if 'fuel' in fs:
        for label, key in (('fuel, FASTSim curve as map', 'fuel'),
                           ('fuel, speed x torque map', 'fuel_own_map')):
            val = pk.get(key)
            txt = f'{val * J_TO_MJ:>10.4f}{pct(val, fs["fuel"]):>+10.3f}' if val \
                else f'{"n/a":>10}'
            print(f'    {label:<30}{fs["fuel"] * J_TO_MJ:>9.4f}{txt}')
    if 'battery_chemical' in fs:
        val = pk.get('battery_chemical')
        txt = f'{val * J_TO_MJ:>10.4f}{pct(val, fs["battery_chemical"]):>+10.3f}' \
            if val is not None else f'{"n/a":>10}'
        print(f'    {"battery (chemical)":<30}{fs["battery_chemical"] * J_TO_MJ:>9.4f}{txt}')
    if 'battery_chemical' in fs and pk.get('battery_chemical'):
        d = pct(pk['battery_chemical'], fs['battery_chemical'])
        print(f'    battery energy agreement: {d:+.2f} % (goal within 5 %: '
              f'{"met" if abs(d) <= 5.0 else "NOT met"}; motor.regen_blending series, '
              "FASTSim's regenerate-first braking)")
    if pk.get('battery_pedal') is not None:
        val = pk['battery_pedal']
        print(f'    {"battery, pedal blending":<30}{fs["battery_chemical"] * J_TO_MJ:>9.4f}'
              f'{val * J_TO_MJ:>10.4f}{pct(val, fs["battery_chemical"]):>+10.3f}'
              '  (the package default: less regeneration)')
    if 'fuel' in fs and pk.get('fuel_own_map'):
        print("    fuel: FASTSim's engine efficiency is a function of power alone (the same at "
              'every speed for one power), its engine keeps burning fuel for the accessories '
              'when the car coasts or stands; the speed x torque map has the efficiency '
              'falling at low load and high speed, an overrun cut-off and an idle flow')
    worst = max(abs(pct(pk[k], fs[k])) for k in ('tractive_pos', 'aero', 'rolling'))
    verdict = 'met' if worst <= 0.5 else 'NOT met'
    print(f'    road-load agreement: worst {worst:.3f} % (goal within 0.5 %: {verdict}); '
          f'trace RMS {r["report"].rms_error_m_per_s * 3.6:.3f} km/h, FASTSim cycle met: '
          f'{fs["cyc_met"]}')


def write_configs(folder, names):
    """The mapped configs as flat JSON files (what :func:`package_config` builds)."""
    import json
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        vdict = fastsim_vehicle_dict(VEHICLES[name]['resource'])
        flat = dict(package_flat(name, vdict), **{'vehicle.mass': float(vdict['mass_kilograms'])})
        path = folder / f'fastsim_{name}.json'
        path.write_text(json.dumps(flat, indent=1, sort_keys=True) + '\n')
        print(f'wrote {path} ({len(flat)} parameters)')
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=7, help='timed calls per side (>= 7)')
    ap.add_argument('--vehicle', choices=sorted(VEHICLES), action='append')
    ap.add_argument('--cycle', choices=CYCLES, action='append')
    ap.add_argument('--energy-only', action='store_true',
                    help='one call per side and no timing table: the energies alone')
    ap.add_argument('--write-configs', metavar='DIR',
                    help="write each vehicle's mapped config (flat JSON, FASTSim's mass) to "
                    'DIR/fastsim_<vehicle>.json and exit (test/data: the accuracy tests of '
                    'test/test_speed_scheme.py run on them without fastsim)')
    args = ap.parse_args(argv)
    if args.write_configs:
        return write_configs(pathlib.Path(args.write_configs), args.vehicle or sorted(VEHICLES))
    if args.repeat < 7:
        ap.error(f'--repeat = {args.repeat} is invalid: allowed >= 7')
    warnings.filterwarnings('ignore', category=DeprecationWarning)
    params = DriverParams()
    if args.energy_only:
        print(f'FASTSim {fastsim.__version__} vs vehicle_longdyn.drive_cycle (driver 10 Hz, '
              f'physics {params.physics_rate_hz:g} Hz): energies only, no timing')
    else:
        print(f'FASTSim {fastsim.__version__} walk() vs vehicle_longdyn.drive_cycle(config, '
              f'cycle) (driver 10 Hz; no physics rate: steps up to 100 ms refined to 1 kHz at '
              f'events) and at a fixed {params.physics_rate_hz:g} Hz; median of {args.repeat}, '
              f'alternating; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
        print(f'{"vehicle":<8}{"cycle":<7}{"FASTSim ms":>11}{"package ms":>11}{"ratio":>8}'
              f'{"fixed 1 kHz ms":>15}{"ratio":>8}   accuracy of the timed run vs fixed 1 kHz')
    results = {}
    ok = True
    for name in args.vehicle or sorted(VEHICLES):
        for cycle in args.cycle or CYCLES:
            r = measure(name, cycle, args.repeat, params, args.energy_only)
            results[(name, cycle)] = r
            if args.energy_only:
                continue
            ok = ok and r['moved']
            flag = '' if r['moved'] else '  RESULT DID NOT MOVE'
            c = r['criteria']
            met = (c['rms_kmh'] <= 0.01 and c['tractive_pct'] <= 0.1
                   and c['shift_s'] <= 0.010 + 1e-9)
            print(f'{name:<8}{cycle:<7}{r["fs_s"] * 1e3:>11.2f}{r["pk_s"] * 1e3:>11.1f}'
                  f'{r["pk_s"] / r["fs_s"]:>7.1f}x{r["fixed_s"] * 1e3:>15.1f}'
                  f'{r["fixed_s"] / r["fs_s"]:>7.0f}x   RMS {c["rms_kmh"]:.4f} km/h (<= 0.01), '
                  f'E+ {c["tractive_pct"]:.4f} % (<= 0.1), {c["shifts"]} shifts within '
                  f'{c["shift_s"] * 1e3:.0f} ms (<= 10), max |slip| {c["slip"][0]:.4f} vs '
                  f'{c["slip"][1]:.4f}: {"met" if met else "NOT met"}{flag}')
    print('  (goal: ratio <= 1.0; milestone 1: <= 10x)')
    if not args.energy_only:
        print('  process CPU time of the same calls (median; less sensitive to the load of a '
              'shared machine than wall time):')
        for (name, cycle), r in results.items():
            print(f'    {name:<8}{cycle:<7} FASTSim {r["fs_cpu_s"] * 1e3:8.2f} ms   package '
                  f'{r["pk_cpu_s"] * 1e3:8.2f} ms   ratio {r["pk_cpu_s"] / r["fs_cpu_s"]:.2f}x')
    for (name, cycle), r in results.items():
        st = r['steps']
        if st:
            print(f'  kernel steps of the timed run, {name} {cycle}: {sum(st.values()):,} '
                  f'({st["macro"]:,} accepted macro steps, {st["rejected"]:,} rejected, '
                  f'{st["fine"]:,} fine; fixed 1 kHz: {r["fixed_steps"]:,})')
    for (name, cycle), r in results.items():
        print_energies(name, cycle, r)
    if not ok:
        print('a result did not move with the mass: the timing is not valid')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
