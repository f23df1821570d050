"""The processes of a multi-vehicle run: namespaced sims, a ``cruise`` for each (pure Python).

One function, :func:`multi_vehicle_processes`, builds the list that both
``launch/multi_vehicle.launch.py`` (as ``launch_ros`` ``Node`` actions) and the test
(``test/test_multi_vehicle.py``, as installed executables with ``--ros-args``) start, so the
two cannot disagree. No rclpy or launch import here.

Per vehicle ``NAME`` with its params file: a ``sim`` and a ``cruise`` in the namespace
``/NAME`` (every topic of both is relative, so nothing of one vehicle reaches the other).
Time: with ``clock_owner`` one sim owns ``/clock`` (``publish_clock: true`` at
``real_time_factor``) and every other node follows it (``use_sim_time: true``); with
``clock_owner=''`` no one does and all nodes run on wall time. ``/clock`` and
``/diagnostics`` are global by design.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Sequence, Tuple

__all__ = ['ProcessSpec', 'multi_vehicle_processes', 'DEFAULT_VEHICLES']

#: The default pair: a leader (the sedan) and a follower with another config (the EV).
DEFAULT_VEHICLES: Tuple[Tuple[str, str], ...] = (('leader', 'sedan.yaml'),
                                                 ('follower', 'ev.yaml'))


@dataclass(frozen=True)
class ProcessSpec:
    """One node process: executable, node name, namespace, params files, parameters."""

    executable: str
    name: str
    namespace: str
    params_files: Tuple[str, ...] = ()
    parameters: Dict[str, Any] = field(default_factory=dict)

    @property
    def full_name(self) -> str:
        return f'{self.namespace}/{self.name}'

    def ros_args(self) -> List[str]:
        """The ``--ros-args`` of the process (what launch passes for the same node)."""
        args = ['-r', f'__ns:={self.namespace}', '-r', f'__node:={self.name}']
        for path in self.params_files:
            args += ['--params-file', path]
        for name, value in self.parameters.items():
            args += ['-p', f'{name}:={_yaml_value(value)}']
        return args


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _check_name(name: str) -> None:
    if not name or not (name[0].isalpha() and name.replace('_', 'a').isalnum()):
        raise ValueError(f'vehicle name {name!r} is invalid: allowed a letter followed by '
                         'letters, digits and underscores (it becomes the namespace)')


def multi_vehicle_processes(vehicles: Sequence[Tuple[str, str]] = DEFAULT_VEHICLES, *,
                            clock_owner: str = 'leader', real_time_factor: float = 1.0,
                            cruise_parameters: Dict[str, Any] | None = None
                            ) -> List[ProcessSpec]:
    """The sims and cruise nodes of ``vehicles`` (``(name, params file)`` pairs), in start order.

    ``clock_owner`` names the vehicle whose sim publishes ``/clock`` ('' for wall time);
    ``cruise_parameters`` are passed to every cruise node. Raises ValueError (one line) on a
    bad or repeated vehicle name, an unknown clock owner or a negative real-time factor.
    """
    names = [name for name, _ in vehicles]
    for name in names:
        _check_name(name)
    if len(set(names)) != len(names):
        raise ValueError(f'vehicles = {names} is invalid: every vehicle needs its own name')
    if clock_owner and clock_owner not in names:
        raise ValueError(f'clock_owner = {clock_owner!r} is invalid: allowed one of '
                         f'{", ".join(names)} or \'\' (wall time)')
    if not real_time_factor >= 0.0:
        raise ValueError(f'real_time_factor = {real_time_factor!r} is invalid: allowed >= 0')
    sims, cruises = [], []
    for name, params_file in vehicles:
        ns = f'/{name}'
        if name == clock_owner:
            sim_params = {'publish_clock': True, 'real_time_factor': float(real_time_factor)}
        else:
            sim_params = {'use_sim_time': bool(clock_owner)}
        sims.append(ProcessSpec('sim', 'sim', ns, (params_file,), sim_params))
        cruises.append(ProcessSpec('cruise', 'cruise', ns, (),
                                   {'use_sim_time': bool(clock_owner), 'sim_node': 'sim',
                                    **(cruise_parameters or {})}))
    # the clock owner first, so the followers find /clock when they start
    sims.sort(key=lambda spec: spec.namespace != f'/{clock_owner}')
    return sims + cruises
