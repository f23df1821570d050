"""Build the kernel's ahead-of-time compiled entries (:mod:`.precompiled`) with ``numba.pycc``.

::

    python -m vehicle_longdyn.physics.aot_build DIR

writes ``DIR/_aot_kernel<suffix>`` (``setup.py`` runs it at ``colcon build`` with ``DIR`` the
built package's ``physics`` folder) unless the one there was built from the same sources.
Each entry is a thin wrapper compiled for its signature around the function's numba
dispatcher, so the function and everything it calls are compiled with the JIT's own options
(no reference counting, numpy's error model). The CPU is generic x86-64 (or the platform's
baseline), not this host's: an installed tree copied to an older CPU still runs. Prints one
line; exit status 0 (built or up to date) or 1 (not built, the reason: no C compiler, ...;
the package then compiles with the JIT as before).
"""

import argparse
import importlib
import importlib.util
import os
import shutil
import sys
import sysconfig
import tempfile
import time
import warnings

from vehicle_longdyn.physics import kernel  # noqa: F401 - every component: the full layout
from vehicle_longdyn.physics import layout
from vehicle_longdyn.physics import precompiled

NAME = precompiled.MODULE.rpartition('.')[2]


def output_path(directory: str) -> str:
    """Where the module goes in ``directory``."""
    return os.path.join(directory, NAME + sysconfig.get_config_var('EXT_SUFFIX'))


def built_stamp(path: str):
    """The stamp of the module at ``path`` (loaded under a private name), or None."""
    if not os.path.isfile(path):
        return None
    try:
        spec = importlib.util.spec_from_file_location(NAME, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.stamp()
    except (ImportError, OSError, AttributeError):
        return None


def _wrapper(target, n_args: int):
    """``entry(a0, .., an) -> target(a0, .., an)``: compiled by pycc around the dispatcher."""
    names = ', '.join(f'a{i}' for i in range(n_args))
    namespace = {'target': target}
    exec(f'def entry({names}):\n    return target({names})\n', namespace)  # noqa: S102
    return namespace['entry']


def build(directory: str) -> str:
    """Compile :data:`~.precompiled.ENTRIES` into ``directory``; return the module's path.

    Raises whatever numba or the C toolchain raise (the caller reports it in one line).
    """
    if not layout.JIT_ENABLED:
        raise RuntimeError('numba is off (VEHICLE_LONGDYN_JIT=0 or not installed)')
    layout.materialize()                # every compiled function a numba dispatcher
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # pycc's pending deprecation
        from numba.pycc import CC
    stamp = precompiled.stamp_of(layout.source_digest())
    tmp = tempfile.mkdtemp(dir=directory, prefix='.aot_build-')
    try:
        cc = CC(NAME)
        cc.output_dir = tmp
        cc.verbose = False

        def stamp_fn():
            return stamp
        cc.export('stamp', 'i8()')(stamp_fn)
        for entry in precompiled.ENTRIES:
            target = getattr(importlib.import_module(entry.module), entry.function)
            cc.export(entry.name, entry.signature)(_wrapper(target, len(entry.arguments)))
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            cc.compile()
        built = [name for name in os.listdir(tmp) if name.startswith(NAME + '.')]
        if len(built) != 1:
            raise RuntimeError(f'pycc wrote {built or "nothing"} in {tmp}')
        path = output_path(directory)
        os.replace(os.path.join(tmp, built[0]), path)
        return path
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='aot_build', description=__doc__.split('\n\n')[0])
    parser.add_argument('directory', help='the folder to write the module into')
    args = parser.parse_args(argv)
    directory = os.path.abspath(args.directory)
    path = output_path(directory)
    stamp = precompiled.stamp_of(layout.source_digest())
    if built_stamp(path) == stamp:
        print(f'aot_build: {path} is up to date')
        return 0
    t0 = time.perf_counter()
    try:
        if not os.path.isdir(directory):
            raise FileNotFoundError(f'folder {directory} does not exist')
        path = build(directory)
    except Exception as exc:  # noqa: BLE001 - any failure: one line, the JIT is used
        reason = ' '.join(str(exc).split())[:300] or type(exc).__name__
        print(f'aot_build: not built ({type(exc).__name__}: {reason}); the kernel will be '
              'compiled by numba on first use')
        return 1
    print(f'aot_build: built {path} in {time.perf_counter() - t0:.1f} s '
          f'({len(precompiled.ENTRIES)} entries)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
