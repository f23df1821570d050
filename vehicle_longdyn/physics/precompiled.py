"""The kernel's entries compiled ahead of time: a run at a fixed rate without numba (issue 13).

numba costs about 0.7 s of CPU in every process before its first compiled call (its import,
its target set-up, loading the cached code), more than the whole of a short ``replay``. The
functions in :data:`ENTRIES`, the ones ``simulate`` at a fixed physics rate calls, are
compiled by :mod:`~vehicle_longdyn.physics.aot_build` (``numba.pycc``, at ``colcon build``)
into the extension module :data:`MODULE` next to this file: the same Python functions and
the same machine code generator as the JIT, so the same numbers (``test_precompiled``).
Loading it needs numpy only.

Without it (no C compiler at build time, a build that failed, ``VEHICLE_LONGDYN_AOT=0``, or a
module built from other sources: its :func:`load` compares the digest it carries with the
sources') the JIT runs as before. An entry is called only with arguments of exactly its
signature (:func:`arguments_match`): compiled code checks nothing, a wrong dtype would crash
it, so any other argument goes to the JIT. :mod:`~vehicle_longdyn.physics.layout` decides.
"""

import importlib
import importlib.util
import os
from typing import NamedTuple, Optional, Tuple

import numpy as np

MODULE = 'vehicle_longdyn.physics._aot_kernel'
"""The extension module of the entries (built next to this file)."""
DISABLE_ENV = 'VEHICLE_LONGDYN_AOT'
"""``VEHICLE_LONGDYN_AOT=0``: never load the entries (the JIT runs everything)."""

_A = 'f8[::1]'      # a C-contiguous float64 vector (p, tab, s, the input columns)
_B = 'u1[::1]'      # a C-contiguous byte vector (the sim node's message buffer)


class Entry(NamedTuple):
    """One precompiled function: ``name`` in :data:`MODULE`, compiled from
    ``module.function`` for the argument types ``arguments`` (numba's notation), returning
    ``returns``."""

    name: str
    module: str
    function: str
    returns: str
    arguments: Tuple[str, ...]

    @property
    def signature(self) -> str:
        return f'{self.returns}({", ".join(self.arguments)})'


ENTRIES = (
    Entry('kernel_run', 'vehicle_longdyn.physics.kernel', 'run', 'i8',
          (_A, _A, _A, _A, _A, _A, 'i8[::1]', _A, 'f8', 'i8', 'i8', 'f8[:, ::1]')),
    Entry('system_energy', 'vehicle_longdyn.physics.kernel', 'system_energy', 'f8', (_A, _A)),
    Entry('static_loads', 'vehicle_longdyn.physics.vehicle', 'static_loads',
          'UniTuple(f8, 2)', (_A, 'f8', 'f8')),
    Entry('gear_ratio', 'vehicle_longdyn.physics.gearbox', 'gear_ratio', 'f8', (_A, _A, 'i8')),
    Entry('delay_steps', 'vehicle_longdyn.physics.actuators', 'delay_steps', 'i8',
          ('f8', 'f8')),
    Entry('kernel_record', 'vehicle_longdyn.physics.kernel', 'record', 'void',
          (_A, _A, 'f8', 'f8[:, ::1]', 'i8')),
    Entry('frame_tick', 'vehicle_longdyn.physics.frame_tick', 'tick', 'b1',
          (_A, _A, _A, _A, 'f8', 'f8[:, ::1]', _A, 'i8[::1]', _B, _B, _B, 'i8[:, ::1]')),
)
"""What ``simulate(config, cycle, physics_rate_hz=...)`` calls from Python (replay's path),
and the ``sim`` node: its tick (:mod:`.frame_tick`) and ``Simulator.state``."""

_BY_FUNCTION = {(e.module, e.function): e for e in ENTRIES}
_I8 = (-2 ** 63, 2 ** 63)
_DTYPES = {'f8': np.dtype(np.float64), 'i8': np.dtype(np.int64), 'u1': np.dtype(np.uint8)}


def entry_of(module: str, function: str) -> Optional[Entry]:
    """The entry compiled from ``module.function``, or None."""
    return _BY_FUNCTION.get((module, function))


def available() -> bool:
    """True if the module is installed and not disabled (it is not loaded here)."""
    if os.environ.get(DISABLE_ENV, '1') == '0':
        return False
    try:
        return importlib.util.find_spec(MODULE) is not None
    except (ImportError, ValueError):
        return False


def stamp_of(digest: str) -> int:
    """The number the module carries for the sources' digest (a hex SHA-256)."""
    return int(digest[:15], 16)


def load(digest: str):
    """The module if it loads and was built from the sources of ``digest``; else None."""
    try:
        module = importlib.import_module(MODULE)
        return module if module.stamp() == stamp_of(digest) else None
    except (ImportError, OSError, AttributeError):
        return None


def _matches(kind: str, value) -> bool:
    if kind == 'f8':
        return isinstance(value, float)          # float and np.float64, nothing converted
    if kind == 'i8':
        return isinstance(value, (int, np.int64)) and not isinstance(value, bool) \
            and _I8[0] <= value < _I8[1]
    dtype, _, dims = kind.partition('[')
    return (type(value) is np.ndarray and value.dtype == _DTYPES[dtype]
            and value.ndim == dims.count(',') + 1 and value.flags.c_contiguous
            and value.flags.aligned and value.flags.writeable)


def arguments_match(entry: Entry, args) -> bool:
    """True if ``args`` have exactly the types of ``entry``'s signature (numba's JIT would
    compile the same specialisation for them)."""
    return len(args) == len(entry.arguments) and all(
        _matches(kind, value) for kind, value in zip(entry.arguments, args))
