"""Driveline losses between the source and the driven wheels (Mashadi & Crolla 3.13.1).

Parameter group ``driveline``. Each component (gearbox per gear, final drive, other) loses
``T_loss = T_0 + k_T |T_in| + k_w w_in`` (3.194: dry friction that grows with the load, and a
torque-independent drag; viscous churning that grows with the speed). The load-dependent
term is the efficiency, ``k_T = 1 - eta``: forward flow (the source drives the wheels) passes
``eta n T_c`` with ``eta = eta_g eta_f eta_other`` of the engaged gear (3.195-3.196), reverse
flow (the wheels drive the source) ``n T_c / eta'`` (3.197-3.199). The drag and viscous terms
oppose the rotation in both flows; reflected to the wheels (``VehicleConfig.driveline_drag``)
they take ``D sgn(w) + K w`` off the wheel torque; the kernel integrates ``D`` as dry friction
(with the brakes: a wheel it would reverse within a step stops) and ``K w`` implicitly (a
stiff viscous drag on a light wheel group stays stable). With ``T_0 = k_w = 0`` (the
defaults) this is exactly the constant-efficiency model. The loss ``(n T_c - T_w) w_wheels``
is booked as driveline loss by the kernel.
"""

from vehicle_longdyn.physics.layout import jit, PARAMS

EFFICIENCY_OFFSET, EFFICIENCY_REVERSE, DRAG_OFFSET = PARAMS.allocate(
    'driveline', 'efficiency_offset', 'efficiency_reverse', 'drag_offset')


def pack(config, p, tab):
    gears = range(1, config.n_gears + 1)
    p[EFFICIENCY_OFFSET] = len(tab)
    tab.extend(config.gear_efficiency(g) for g in gears)
    p[EFFICIENCY_REVERSE] = config.driveline.efficiency_reverse
    p[DRAG_OFFSET] = len(tab)
    for g in gears:
        tab.extend(config.driveline_drag(g))


@jit
def gear_efficiency(p, tab, gear):
    """Forward-flow overall efficiency of a forward gear (3.196)."""
    return tab[int(p[EFFICIENCY_OFFSET]) + gear - 1]


@jit
def drag_terms(p, tab, gear):
    """``(D, K)``: the speed-independent loss torque and the viscous coefficient of ``gear``
    reflected to the driven wheels (N m, N m s/rad). The kernel applies ``D`` as dry
    friction (it stops a wheel, never reverses it) and ``K`` implicitly."""
    k = int(p[DRAG_OFFSET]) + 2 * (gear - 1)
    return tab[k], tab[k + 1]


@jit
def drag_torque(p, tab, gear, w_wheel):
    """Speed-independent plus viscous loss torque reflected to the wheels, N m (signed)."""
    k = int(p[DRAG_OFFSET]) + 2 * (gear - 1)
    sgn = 1.0 if w_wheel > 0.0 else (-1.0 if w_wheel < 0.0 else 0.0)
    return tab[k] * sgn + tab[k + 1] * w_wheel


@jit
def wheel_torque(p, tab, gear, n, t_source, w_wheel):
    """Torque at the driven wheels from the source torque ``t_source`` in ``gear``, N m."""
    if t_source >= 0.0:
        t = gear_efficiency(p, tab, gear) * n * t_source         # forward flow (3.195-3.196)
    else:
        t = n * t_source / p[EFFICIENCY_REVERSE]                 # reverse flow (3.197-3.199)
    return t - drag_torque(p, tab, gear, w_wheel)


@jit
def source_torque_for(p, tab, gear, n, t_wheel, w_wheel):
    """The source torque that gives ``t_wheel`` at the driven wheels (inverse of
    :func:`wheel_torque`), N m."""
    t_wheel = t_wheel + drag_torque(p, tab, gear, w_wheel)
    if t_wheel >= 0.0:
        return t_wheel / (gear_efficiency(p, tab, gear) * n)
    return t_wheel * p[EFFICIENCY_REVERSE] / n
