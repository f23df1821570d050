"""vehicle_longdyn: vehicle longitudinal dynamics for ROS 2 and for Python.

The public Python API (stable names, no ROS needed)::

    import vehicle_longdyn as vl

    config = vl.load_config('sedan')              # a shipped name, or a params file path
    run = vl.drive_cycle(config, 'wltc_class3b')  # driver model: speed cycle -> pedals
    result = vl.simulate(config, run.pedals)      # numpy arrays per channel, energy terms
    report = vl.performance(config)               # top speed, 0-100 km/h, per-gear limits
    fit = vl.fit_coastdown(['cd_bag'])            # road load and rotating inertia
    table = vl.sweep('study.yaml', 'results/')    # a study on Dask -> pyarrow table

Also :func:`simulate_many` and :func:`drive_cycles` (many configs or cycles at once, on
every core), :func:`config_from_flat`, :class:`Simulator` (the stepping simulator of the ``sim``
node), and the types :class:`VehicleConfig`, :class:`PedalCycle`, :class:`SimResult`,
:class:`CycleRun`, :class:`ConfigError`. Each name is imported when it is first used, so
``import vehicle_longdyn`` loads nothing else (see ``docs/interfaces.md#python-api``).
"""

from vehicle_longdyn.lazy import lazy_names

# public name -> the module that defines it
_PUBLIC = {
    'load_config': 'vehicle_longdyn.api',
    'config_from_flat': 'vehicle_longdyn.api',
    'simulate': 'vehicle_longdyn.api',
    'drive_cycle': 'vehicle_longdyn.api',
    'simulate_many': 'vehicle_longdyn.api',
    'drive_cycles': 'vehicle_longdyn.api',
    'CycleRun': 'vehicle_longdyn.api',
    'performance': 'vehicle_longdyn.api',
    'fit_coastdown': 'vehicle_longdyn.api',
    'sweep': 'vehicle_longdyn.sweeps.runner',
    'Simulator': 'vehicle_longdyn.physics.model',
    'VehicleConfig': 'vehicle_longdyn.physics.params',
    'PedalCycle': 'vehicle_longdyn.physics.records',
    'SimResult': 'vehicle_longdyn.physics.records',
    'ConfigError': 'vehicle_longdyn.io.config',
}

__all__ = sorted(_PUBLIC)


__getattr__, __dir__ = lazy_names(globals(), _PUBLIC)
