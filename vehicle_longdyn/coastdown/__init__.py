"""Offline coast-down fitting (docs/model.md#coast-down, Mashadi & Crolla 3.12), numpy + scipy.

The names below are imported when first used (PEP 562), so a module that needs only the
procedure settings (``coastdown.procedure``, read by every tool's settings) does not load
scipy and the fitting code.
"""

from vehicle_longdyn.lazy import lazy_names

# public name -> the module of this package that defines it
_PUBLIC = {
    'CoastdownFit': 'fit', 'Coefficients': 'fit', 'fit_coastdown': 'fit', 'Precision': 'fit',
    'fit_integrated': 'methods', 'fit_trace': 'methods', 'fit_two_point': 'methods',
    'riccati_speed': 'methods', 'RunFit': 'methods', 'two_point_bands': 'methods',
    'CoastdownError': 'segments', 'CoastRun': 'segments', 'find_coast_segments': 'segments',
    'RunMarker': 'segments',
}

__all__ = ['CoastdownError', 'CoastdownFit', 'CoastRun', 'Coefficients', 'fit_coastdown',
           'fit_integrated', 'fit_trace', 'fit_two_point', 'find_coast_segments', 'Precision',
           'riccati_speed', 'RunFit', 'RunMarker', 'two_point_bands']


__getattr__, __dir__ = lazy_names(
    globals(), {name: f'{__name__}.{module}' for name, module in _PUBLIC.items()})
