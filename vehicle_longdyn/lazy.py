"""Public names of a package imported when first used (PEP 562).

A package's ``__init__`` that re-exports the names of its modules would import every one of
them (and scipy, numba ...) whenever any module of the package is imported; with
:func:`lazy_names` it imports each only when the name is first read, so a tool's start-up
loads what it runs and nothing more::

    __getattr__, __dir__ = lazy_names(globals(), {'fit': 'vehicle_longdyn.coastdown.fit'})
"""

import importlib
from typing import Callable, Dict, Mapping, Tuple


def lazy_names(namespace: Dict, public: Mapping[str, str]) -> Tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` of the package whose globals are ``namespace``; ``public``
    maps each name to the (absolute) module that defines it."""
    package = namespace['__name__']
    public = dict(public)

    def __getattr__(name):
        module = public.get(name)
        if module is None:
            raise AttributeError(f'module {package!r} has no attribute {name!r}')
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(public))
    return __getattr__, __dir__
