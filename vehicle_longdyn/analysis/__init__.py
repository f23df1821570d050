"""Textbook analyses of vehicle longitudinal performance (pure numpy/scipy, no ROS).

Closed forms (Mashadi & Crolla ch. 3) in :mod:`.closed_forms`; analyses of a whole
:class:`~vehicle_longdyn.physics.params.VehicleConfig`: the WOT forces and the equivalent mass in
:mod:`.wot_forces`, balance points, gradeability and the power split in :mod:`.grades`, shift
points, the 0-100 km/h run and the report in :mod:`.performance`.
"""

from vehicle_longdyn.analysis.closed_forms import (  # noqa: F401
    coastdown_two_point, cpp_max_speed, cpp_power_for, cpp_time_distance, ctp_gear_ends,
    GearEnd)
from vehicle_longdyn.analysis.grades import (  # noqa: F401
    adhesion_grade, balance_point, balance_point_quadratic, balance_points, GearGrade,
    GearLimit, gradeability, max_grade, power_split, PowerSplit)
from vehicle_longdyn.analysis.performance import (  # noqa: F401
    driveline_efficiency, DrivelineEfficiency, GearSummary, optimal_shift_points,
    performance_report, PerformanceReport, shift_speed_sweep, ShiftPoint, wot_run, WotRun)
from vehicle_longdyn.analysis.wot_forces import (  # noqa: F401
    equivalent_mass, equivalent_masses, EquivalentMass, kinematic_speed_m_per_s, resistance_n,
    tractive_force_n)
