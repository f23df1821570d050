"""Internal combustion engine: full-load curve, part throttle, motoring, rev limiter.

Parameter group ``engine`` (Mashadi & Crolla 3.2-3.3, 3.13.2): the WOT curve as a polynomial
in rpm or a PCHIP table; part throttle ``linear``, ``mt`` (exponential) or ``map``
(bilinear throttle x speed table); closed-throttle motoring ``-(k0 + k1 w)``; no positive
torque at and above ``max_rpm``.
"""

import math

import numpy as np

from vehicle_longdyn.interfaces import RAD_PER_S_TO_RPM, RPM_TO_RAD_PER_S
from vehicle_longdyn.physics.errors import fail
from vehicle_longdyn.physics.fuel import bracket
from vehicle_longdyn.physics.layout import jit, jit_inline, PARAMS, STATE
from vehicle_longdyn.physics.maps import pchip_slopes
from vehicle_longdyn.physics.packed_tables import exact_memo
from vehicle_longdyn.physics.sources.common import IDLE, INERTIA, LAUNCH, LIMITER_START, \
    MAX_SPEED

NAME = 'ice'
PARAMETER_GROUP = 'engine'
(WOT_KIND, WOT_OFF, WOT_N, PART_THROTTLE, MT_A, MT_B, MT_C, MT_D, MT_LOG0, MAP_OFF, MAP_NT,
 MAP_NS, K0, K1) = PARAMS.allocate('engine', 'wot_kind', 'wot_offset', 'wot_n', 'part_throttle',
                                   'mt_a', 'mt_b', 'mt_c', 'mt_d', 'mt_log_factor_closed',
                                   'map_offset', 'map_n_throttle', 'map_n_speed', 'friction_k0',
                                   'friction_k1')
# the mt factor ln(1 + exp(A - B th%)) of the last throttle a step used (it changes only with
# the throttle: held over many steps): throttle, factor, 1 once set (a zero state has none)
MT_MEMO_THROTTLE, MT_MEMO_LOG, MT_MEMO_SET = STATE.allocate(
    'engine', 'mt_memo_throttle', 'mt_memo_log_factor', 'mt_memo_set')
# the full-load table's segment of the last step (a guess: any value is safe)
WOT_SEGMENT = STATE.allocate('engine', 'wot_segment')
PART_THROTTLE_CODES = {'linear': 0.0, 'mt': 1.0, 'map': 2.0}
MT = PART_THROTTLE_CODES['mt']
MT_LOG_LIMIT = 700.0   # exp(709.8) is the largest double: refuse a factor beyond e^700


def inertia_kg_m2(config) -> float:
    return config.engine.inertia_kg_m2


def idle_speed_rad_per_s(config) -> float:
    return config.engine.idle_rpm * RPM_TO_RAD_PER_S


def max_speed_rad_per_s(config) -> float:
    return config.engine.max_rpm * RPM_TO_RAD_PER_S


def launch_speed_rad_per_s(config) -> float:
    return config.engine.launch_rpm * RPM_TO_RAD_PER_S


def check(config):
    """Refuse ``mt`` coefficients whose factor [1 + exp(A - B th%)]^((C - rpm)/D) overflows."""
    eng = config.engine
    if eng.part_throttle != 'mt':
        return
    expo = max(abs(eng.mt_c_rpm), abs(eng.mt_c_rpm - eng.max_rpm)) / eng.mt_d_rpm
    x = max(eng.mt_a, eng.mt_a - 100.0 * eng.mt_b_per_percent)
    log_factor = expo * (x + math.log1p(math.exp(-x)) if x > 0.0 else math.log1p(math.exp(x)))
    if log_factor > MT_LOG_LIMIT:
        fail('engine.mt_a', eng.mt_a,
             f'mt coefficients whose factor [1 + exp(A - B th%)]^((C - rpm)/D) stays below '
             f'e^{MT_LOG_LIMIT:g} from 0 to engine.max_rpm (here e^{log_factor:.4g}: check '
             'engine.mt_a, mt_b, mt_c, mt_d)')


def pack(config, p, tab):
    eng = config.engine
    p[IDLE] = idle_speed_rad_per_s(config)
    p[MAX_SPEED] = max_speed_rad_per_s(config)
    p[LAUNCH] = launch_speed_rad_per_s(config)
    p[INERTIA] = eng.inertia_kg_m2


def pack_curves(config, p, tab):
    """The engine's tables (packed for every source: the motor keeps a valid curve too)."""
    eng = config.engine
    p[WOT_OFF] = len(tab)
    if eng.wot_torque_poly:
        p[WOT_KIND] = 0.0
        p[WOT_N] = len(eng.wot_torque_poly)
        tab.extend(eng.wot_torque_poly)
    else:
        p[WOT_KIND] = 1.0
        p[WOT_N] = len(eng.wot_speeds_rpm)
        tab.extend(packed_wot_table(eng.wot_speeds_rpm, eng.wot_torques_nm))
    p[PART_THROTTLE] = PART_THROTTLE_CODES[eng.part_throttle]
    p[MT_A], p[MT_B], p[MT_C], p[MT_D] = eng.mt_a, eng.mt_b_per_percent, eng.mt_c_rpm, eng.mt_d_rpm
    p[MT_LOG0] = math.log1p(math.exp(eng.mt_a))     # ln(1 + e^A): the closed-throttle factor
    p[MAP_OFF] = len(tab)
    p[MAP_NT] = len(eng.map_throttles)
    p[MAP_NS] = len(eng.map_speeds_rpm)
    tab.extend(eng.map_throttles)
    tab.extend(np.asarray(eng.map_speeds_rpm) * RPM_TO_RAD_PER_S)
    tab.extend(eng.map_torques_nm)
    p[K0] = eng.friction_k0_nm
    p[K1] = eng.friction_k1_nm_s_per_rad


def wot_table(speeds_rpm, torques_nm):
    """The tabulated full-load curve as packed: speeds (rad/s), torques (N m), then
    :func:`wot_cubic_coefficients`."""
    x = np.asarray(speeds_rpm) * RPM_TO_RAD_PER_S
    y = np.asarray(torques_nm)
    return np.concatenate([x, y, wot_cubic_coefficients(x, y)])


#: :func:`wot_table`'s values, built once per distinct curve (the packing of a config)
packed_wot_table = exact_memo(wot_table)


def wot_cubic_coefficients(x, y):
    """Per breakpoint ``i`` the PCHIP cubic of the segment from it in powers of ``t = w - x_i``:
    ``y_i + t (m_i + t (c2_i + t c3_i))``, packed ``m`` (n), ``c2`` (n), ``c3`` (n; the last of
    c2 and c3 are 0: the curve is held beyond the table). The Hermite form's coefficients
    (``s`` the segment's secant, ``h`` its length): ``c2 = (3 s - 2 m_i - m_i+1) / h``,
    ``c3 = (m_i + m_i+1 - 2 s) / h^2``; the kernel evaluates them without a division."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    m = pchip_slopes(x, y)
    h = np.diff(x)
    sec = np.diff(y) / h
    c2 = np.zeros(len(x))
    c3 = np.zeros(len(x))
    c2[:-1] = (3.0 * sec - 2.0 * m[:-1] - m[1:]) / h
    c3[:-1] = (m[:-1] + m[1:] - 2.0 * sec) / (h * h)
    return np.concatenate([m, c2, c3])


@jit
def wot_torque(p, tab, w):
    """Full-load torque at engine speed ``w`` (rad/s): polynomial in rpm or PCHIP table
    (held at the end values beyond it; :func:`wot_cubic_coefficients`)."""
    return wot_torque_from(p, tab, w, -1)[0]


@jit_inline
def wot_torque_from(p, tab, w, guess):
    """:func:`wot_torque` trying the table's segment ``guess`` first (the last step's: the
    engine's speed moves little in a step), and the segment used, ``(torque, i)`` (``guess``
    itself where none was: the polynomial, beyond the table). The same torque: only one
    segment of the strictly increasing speeds holds ``w``."""
    off = int(p[WOT_OFF])
    n = int(p[WOT_N])
    if p[WOT_KIND] < 0.5:
        rpm = w * RAD_PER_S_TO_RPM
        acc = 0.0
        for i in range(n):
            acc = acc * rpm + tab[off + i]
        return acc, guess
    xs = off
    if w <= tab[xs]:
        return tab[off + n], guess
    if w >= tab[xs + n - 1]:
        return tab[off + 2 * n - 1], guess
    if 0 <= guess <= n - 2 and tab[xs + guess] < w <= tab[xs + guess + 1]:
        i = guess
    else:
        i = 0
        while tab[xs + i + 1] < w:
            i += 1
    t = w - tab[xs + i]
    k = off + 2 * n + i                  # m_i; c2_i n further, c3_i 2 n further
    return tab[off + n + i] + t * (tab[k] + t * (tab[k + n] + t * tab[k + 2 * n])), i


@jit
def closed_throttle_torque(p, w):
    """Motoring torque T_closed = -(k0 + k1 w) of a turning engine (3.13.2)."""
    if w <= 0.0:
        return 0.0
    return -(p[K0] + p[K1] * w)


@jit
def mt_log_factor(p, throttle):
    """ln(1 + exp(A - B th%)) of the mt part-throttle model at throttle 0..1."""
    return math.log1p(math.exp(p[MT_A] - p[MT_B] * 100.0 * throttle))


@jit
def torque(p, tab, throttle, w):
    """Engine torque at throttle 0..1 and speed ``w`` (rad/s), with the rev limiter."""
    return torque_with(p, tab, throttle, w,
                       mt_log_factor(p, throttle) if p[PART_THROTTLE] == MT else 0.0)


@jit
def torque_in_step(p, tab, s, throttle, w):
    """:func:`torque` in the kernel's step: the mt factor of a throttle the last step used
    again is taken from the state (the same number: a throttle held over many steps costs
    one ``log1p(exp(.))``, not one per step), and the full-load table's segment is guessed
    from the last step's (:func:`wot_torque_from`)."""
    if p[PART_THROTTLE] != MT:
        t, i = torque_from(p, tab, throttle, w, 0.0, int(s[WOT_SEGMENT]))
    else:
        if s[MT_MEMO_SET] != 1.0 or s[MT_MEMO_THROTTLE] != throttle:
            s[MT_MEMO_LOG] = mt_log_factor(p, throttle)
            s[MT_MEMO_THROTTLE] = throttle
            s[MT_MEMO_SET] = 1.0
        t, i = torque_from(p, tab, throttle, w, s[MT_MEMO_LOG], int(s[WOT_SEGMENT]))
    s[WOT_SEGMENT] = i
    return t


@jit
def torque_with(p, tab, throttle, w, log_factor):
    """:func:`torque` given the mt factor ``log_factor`` = :func:`mt_log_factor` of this
    throttle (unused by the other part-throttle models)."""
    return torque_from(p, tab, throttle, w, log_factor, -1)[0]


@jit_inline
def torque_from(p, tab, throttle, w, log_factor, guess):
    """:func:`torque_with` from the full-load segment ``guess`` (:func:`wot_torque_from`):
    ``(torque, segment)``."""
    kind = p[PART_THROTTLE]
    i = guess
    if kind < 0.5:      # linear
        wot, i = wot_torque_from(p, tab, w, guess)
        t = throttle * wot + (1.0 - throttle) * closed_throttle_torque(p, w)
    elif kind < 1.5:
        # mt: T_mt = T_WOT [1 + exp(A - B th%)]^((C - rpm)/D) (part-load tests), shifted
        # linearly in throttle so that closed throttle is exactly the motoring torque:
        # T = T_mt(th) - (1 - th) (T_mt(0) - T_closed)
        # (x^y as exp(y ln x), ln(1 + e^A) of closed throttle packed once: no pow per step)
        wot, i = wot_torque_from(p, tab, w, guess)
        expo = (p[MT_C] - w * RAD_PER_S_TO_RPM) / p[MT_D]
        t_mt = wot * math.exp(expo * log_factor)
        # closed throttle has the closed-throttle factor itself: the same exp, taken once
        t_mt0 = t_mt if log_factor == p[MT_LOG0] else wot * math.exp(expo * p[MT_LOG0])
        t = t_mt - (1.0 - throttle) * (t_mt0 - closed_throttle_torque(p, w))
    else:               # map: bilinear throttle x speed table (includes motoring)
        off = int(p[MAP_OFF])
        nt = int(p[MAP_NT])
        ns = int(p[MAP_NS])
        a, u = bracket(tab, off, nt, throttle)
        b, q = bracket(tab, off + nt, ns, w)
        z = off + nt + ns
        t00 = tab[z + a * ns + b]
        t01 = tab[z + a * ns + b + 1]
        t10 = tab[z + (a + 1) * ns + b]
        t11 = tab[z + (a + 1) * ns + b + 1]
        t = (1 - u) * ((1 - q) * t00 + q * t01) + u * ((1 - q) * t10 + q * t11)
    w_max = p[MAX_SPEED]
    if w >= w_max:
        closed = closed_throttle_torque(p, w)
        if t > closed:
            t = closed      # rev limiter: fuel cut at and above max speed
    elif w > LIMITER_START * w_max and t > 0.0:
        # the limiter fades positive torque out over the last 0.1 % (no bang-bang chatter)
        t *= (w_max - w) / ((1.0 - LIMITER_START) * w_max)
    return t, i
