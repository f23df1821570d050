"""Textbook analyses of vehicle longitudinal performance (pure numpy/scipy, no ROS).

Closed forms (Mashadi & Crolla ch. 3) in :mod:`.closed_forms`; analyses of a whole
:class:`~vehicle_longdyn.physics.params.VehicleConfig`: the WOT forces and the equivalent mass in
:mod:`.wot_forces`, balance points, gradeability and the power split in :mod:`.grades`, shift
points, the 0-100 km/h run and the report in :mod:`.performance`. The names below are imported
when first used (:mod:`vehicle_longdyn.lazy`): a tool that needs one analysis (``replay``'s
consumption table) does not load scipy and the others.
"""

from vehicle_longdyn.lazy import lazy_names

# module of this package -> the public names it defines
_MODULES = {
    'closed_forms': ('coastdown_two_point', 'cpp_max_speed', 'cpp_power_for',
                     'cpp_time_distance', 'ctp_gear_ends', 'GearEnd'),
    'grades': ('adhesion_grade', 'balance_point', 'balance_point_quadratic', 'balance_points',
               'GearGrade', 'GearLimit', 'gradeability', 'max_grade', 'power_split',
               'PowerSplit'),
    'performance': ('driveline_efficiency', 'DrivelineEfficiency', 'GearSummary',
                    'optimal_shift_points', 'performance_report', 'PerformanceReport',
                    'shift_speed_sweep', 'ShiftPoint', 'wot_run', 'WotRun'),
    'wot_forces': ('equivalent_mass', 'equivalent_masses', 'EquivalentMass',
                   'kinematic_speed_m_per_s', 'resistance_n', 'tractive_force_n'),
}

__all__ = sorted(name for names in _MODULES.values() for name in names)

__getattr__, __dir__ = lazy_names(
    globals(), {name: f'{__name__}.{module}' for module, names in _MODULES.items()
                for name in names})
