"""Sensor models of the sim's published outputs (issue 11 item 4), off by default.

Per output ``<o>`` of :data:`SENSED_OUTPUTS` the parameters ``sensors.<o>.noise_std``,
``sensors.<o>.bias``, ``sensors.<o>.resolution`` (in the output's unit) and
``sensors.<o>.latency_s``, and one ``sensors.seed``. At every publish tick ``k`` (time
``t_k``) the measurement of the true value ``x(t_k)`` is

    ``y_k = q(x(t_k) + bias + noise_std z_k)``,   ``q(u) = resolution round(u / resolution)``

with ``z_k`` standard normal white noise, independent per output and per sample, drawn from a
generator seeded with ``[sensors.seed, index of the output]`` (so a run is reproducible, and
one output's noise does not depend on which other outputs are noisy); ``resolution = 0`` means
no quantisation. A wheel-speed encoder of ``N`` counts per revolution read once per publish
period ``T`` (``1 / rate_hz``) resolves ``2 pi / (N T)`` rad/s: give that as
``sensors.wheel_speed.resolution``.

**Latency**: the measurement of tick ``k`` is published ``latency_s`` later, rounded to whole
ticks (``round(latency_s rate_hz)``), at tick ``k + m``; a stamped message carries the stamp
``t_k``, the time the value was true. Until ``m`` ticks have run there is nothing to publish.

**Covariance** (``odom``'s twist): ``noise_std^2 + resolution^2 / 12`` (the quantisation error
as a uniform one); the bias is a systematic error and not in the covariance.

This module is pure Python (the node adapter is ``nodes/sensors.py``).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Dict, NamedTuple, Optional, Tuple

import numpy as np

from vehicle_longdyn.interfaces import SENSED_OUTPUTS
from vehicle_longdyn.physics.params import ParameterGroup, spec

KINDS = ('noise_std', 'bias', 'resolution', 'latency_s')
MAX_LATENCY_S = 10.0
_BLOCK = 256          # normal draws per refill


def _fields():
    out = [('seed', int, spec(0, 0, 2 ** 31 - 1,
                              desc='seed of the sensor noise (the same seed, the same noise)'))]
    for name, unit in SENSED_OUTPUTS.items():
        what = name.replace('_', ' ')
        out += [
            (f'{name}_noise_std', float,
             spec(0.0, 0.0, 1e6, unit=unit,
                  desc=f'{what} sensor: standard deviation of its white noise (0 = none)')),
            (f'{name}_bias', float,
             spec(0.0, -1e6, 1e6, unit=unit, desc=f'{what} sensor: constant bias')),
            (f'{name}_resolution', float,
             spec(0.0, 0.0, 1e6, unit=unit,
                  desc=f'{what} sensor: quantisation step (0 = none)')),
            (f'{name}_latency_s', float,
             spec(0.0, 0.0, MAX_LATENCY_S, unit='s',
                  desc=f'{what} sensor: publication latency, whole ticks (0 = none)')),
        ]
    return out


_NAMES = {'seed': 'sensors.seed'}
_NAMES.update({f'{name}_{kind}': f'sensors.{name}.{kind}'
               for name in SENSED_OUTPUTS for kind in KINDS})

SensorSettings = dataclasses.make_dataclass(
    'SensorSettings', _fields(), bases=(ParameterGroup,), frozen=True,
    namespace={'PARAMETER_NAMES': _NAMES,
               '__doc__': 'Sensor model parameters of the sim (``sensors.*``), off by default.'})


class Measurement(NamedTuple):
    """One published sample: the tick time it was true (ns), measured and true values, and
    what else was true then (``extra``, e.g. the distance that goes with a speed)."""

    stamp_ns: int
    value: float
    true: float
    extra: object = None


class SensorChannel:
    """The sensor of one output: noise, bias, quantisation and latency in ticks."""

    def __init__(self, noise_std: float, bias: float, resolution: float, delay_ticks: int,
                 seed: Tuple[int, int]):
        self.noise_std = noise_std
        self.bias = bias
        self.resolution = resolution
        self.delay_ticks = delay_ticks
        self._seed = seed
        self.ideal = noise_std == 0.0 and bias == 0.0 and resolution == 0.0 \
            and delay_ticks == 0
        self.reset()

    def reset(self) -> None:
        """Back to the start: the same noise sequence again, nothing queued."""
        self._rng = np.random.default_rng(list(self._seed))
        self._normals = np.empty(0)
        self._next = 0
        self._queue = collections.deque()

    @property
    def variance(self) -> float:
        """Variance of the measurement error about ``true + bias``."""
        return self.noise_std ** 2 + self.resolution ** 2 / 12.0

    def _normal(self) -> float:
        if self._next >= self._normals.size:
            self._normals = self._rng.standard_normal(_BLOCK)
            self._next = 0
        z = self._normals[self._next]
        self._next += 1
        return float(z)

    def measure(self, true: float) -> float:
        """The measurement of ``true`` now (draws one noise sample when noisy)."""
        y = true + self.bias
        if self.noise_std > 0.0:
            y += self.noise_std * self._normal()
        if self.resolution > 0.0:
            y = self.resolution * math.floor(y / self.resolution + 0.5)
        return y

    def sample(self, stamp_ns: int, true: float, extra=None) -> Optional[Measurement]:
        """Measure the true value of tick ``stamp_ns``; return what is due for publication."""
        if self.ideal:
            return Measurement(stamp_ns, true, true, extra)
        self._queue.append(Measurement(stamp_ns, self.measure(true), true, extra))
        if len(self._queue) > self.delay_ticks:
            return self._queue.popleft()
        return None


class SensorModel:
    """All sensed outputs of one sim (see the module docstring)."""

    def __init__(self, settings, rate_hz: float):
        self.channels: Dict[str, SensorChannel] = {}
        self.rounded = []             # (parameter, asked s, applied s) where latency rounded
        for index, name in enumerate(SENSED_OUTPUTS):
            latency = getattr(settings, f'{name}_latency_s')
            ticks = int(math.floor(latency * rate_hz + 0.5))
            if abs(ticks / rate_hz - latency) > 1e-9:
                self.rounded.append((f'sensors.{name}.latency_s', latency, ticks / rate_hz))
            self.channels[name] = SensorChannel(
                getattr(settings, f'{name}_noise_std'), getattr(settings, f'{name}_bias'),
                getattr(settings, f'{name}_resolution'), ticks, (settings.seed, index))
        self.ideal = all(c.ideal for c in self.channels.values())

    def reset(self) -> None:
        for channel in self.channels.values():
            channel.reset()

    def sample(self, stamp_ns: int, true_values: Dict[str, float],
               extras: Optional[Dict[str, object]] = None) -> Dict[str, Measurement]:
        """Measure every output's true value of this tick; the samples due now by name."""
        out = {}
        extras = extras or {}
        for name, channel in self.channels.items():
            due = channel.sample(stamp_ns, float(true_values[name]), extras.get(name))
            if due is not None:
                out[name] = due
        return out


__all__ = ['SENSED_OUTPUTS', 'SensorSettings', 'SensorChannel', 'SensorModel', 'Measurement']
