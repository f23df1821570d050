"""The kernel's packed vectors and its compiler switch, shared by every physics component.

The kernel runs on flat float arrays so that numba can compile it: ``p`` (parameters),
``tab`` (tables at offsets stored in ``p``) and ``s`` (the state). Nobody numbers a slot by
hand: each component asks :data:`PARAMS` (or :data:`STATE`) for its named slots when its
module is imported, and keeps the indices as module constants, which numba freezes into the
compiled code. The import order of the components (fixed by
:mod:`vehicle_longdyn.physics.components`) fixes the layout.

:func:`jit` compiles with numba (``njit``, ``nogil``, on-disk ``cache``) when it is installed
and ``VEHICLE_LONGDYN_JIT`` is not ``0``; otherwise the same functions run as plain Python
(same numbers, about 100x slower). numba's cache only watches the file that defines a
function, while a compiled step embeds the code of every component it calls:
:func:`guard_cache` drops the package's cached machine code whenever any physics source
changes, so an edited component can never run stale; a module outside the physics package
whose compiled functions call the kernel (the driver loop) calls :func:`guard_cache` again
after its definitions.
"""

import hashlib
import os
import pathlib

_JIT = os.environ.get('VEHICLE_LONGDYN_JIT', '1') != '0'
if _JIT:
    try:
        import numba
    except ImportError:  # pure-Python path: identical numbers, slower
        _JIT = False

JIT_ENABLED = _JIT
_COMPILED = []


def jit(fn):
    """Compile with numba when enabled; otherwise return the plain Python function.

    For functions that allocate no arrays (the whole kernel): compiled without numba's
    reference counting (each array passed between compiled functions otherwise costs an
    atomic increment and decrement, which was 20-45 % of a physics step) and with numpy's
    floating-point error model (x / 0 is inf or nan, no ZeroDivisionError check at every
    division; the results are the same to the bit). A function that allocates arrays uses
    :func:`jit_alloc` (numba refuses to compile an allocation here).
    """
    return _compile(fn, nrt=False)


def jit_alloc(fn):
    """:func:`jit` for a function that allocates arrays (numba's reference counting on)."""
    return _compile(fn, nrt=True)


def _compile(fn, nrt):
    if _JIT:
        compiled = numba.njit(cache=True, nogil=True, error_model='numpy', _nrt=nrt)(fn)
        _COMPILED.append(compiled)
        return compiled
    return fn


class Layout:
    """Named slots of one packed vector, allocated in the order the components ask."""

    def __init__(self, what: str):
        self.what = what
        self._names = []

    def allocate(self, owner: str, *names: str):
        """Reserve one slot per name for ``owner``; return the index (one name) or indices."""
        start = len(self._names)
        for name in names:
            full = f'{owner}.{name}'
            if full in self._names:
                raise ValueError(f'{self.what} slot {full!r} is allocated twice')
            self._names.append(full)
        indices = tuple(range(start, start + len(names)))
        return indices[0] if len(indices) == 1 else indices

    def allocate_block(self, owner: str, name: str, length: int) -> int:
        """Reserve ``length`` consecutive slots ``owner.name[i]``; return the first index."""
        start = len(self._names)
        self.allocate(owner, *(f'{name}[{i}]' for i in range(length)))
        return start

    @property
    def size(self) -> int:
        return len(self._names)

    @property
    def names(self):
        """Slot names in index order (``owner.name``)."""
        return tuple(self._names)

    def index(self, name: str) -> int:
        return self._names.index(name)


PARAMS = Layout('parameter')
STATE = Layout('state')


def guard_cache() -> None:
    """Drop numba's cached code of the physics package if its sources or layout changed."""
    if not _JIT:
        return
    root = pathlib.Path(__file__).resolve().parent
    sources = sorted(root.rglob('*.py'))
    digest = hashlib.sha256()
    digest.update(repr((PARAMS.names, STATE.names)).encode())   # the layout frozen in the code
    for path in sources:
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    stamp = digest.hexdigest()
    stems = {path.stem for path in sources}
    # compiled code elsewhere (the driver loop) embeds the physics too: guard it as well
    stems.update(pathlib.Path(fn.py_func.__code__.co_filename).stem for fn in _COMPILED)
    dirs = set()
    for fn in _COMPILED:
        try:
            dirs.add(pathlib.Path(fn._cache._cache_path))
        except AttributeError:   # a numba without the attribute: nothing to guard
            continue
    for folder in dirs:
        mark = folder / 'vehicle_longdyn_physics.stamp'
        try:
            if mark.is_file() and mark.read_text() == stamp:
                continue
            for item in folder.glob('*.nb[ic]'):
                if item.name.split('.', 1)[0] in stems:
                    item.unlink()
            folder.mkdir(parents=True, exist_ok=True)
            mark.write_text(stamp)
        except OSError:          # a read-only install: numba falls back to its own checks
            continue
