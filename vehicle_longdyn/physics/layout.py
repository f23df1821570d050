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

Where the ahead-of-time compiled entries are installed (:mod:`.precompiled`, built by
:mod:`.aot_build` at ``colcon build``), numba is not imported when the package is: each
compiled function is a :class:`Deferred` until the first call that the entries do not cover,
which compiles them all with numba (:func:`materialize`), as without the entries. A run that
stays on the entries (``replay``, ``simulate`` at a fixed rate) never imports numba.
"""

import functools
import hashlib
import importlib.util
import os
import pathlib
import sys
import threading

from vehicle_longdyn.physics import precompiled

_JIT = os.environ.get('VEHICLE_LONGDYN_JIT', '1') != '0'
# with the ahead-of-time compiled entries installed, numba is imported on the first call that
# needs it (a function they do not cover), not here: a replay never imports it
_DEFERRED = (_JIT and importlib.util.find_spec('numba') is not None
             and precompiled.available())
if _JIT and not _DEFERRED:
    try:
        import numba
    except ImportError:  # pure-Python path: identical numbers, slower
        _JIT = False

JIT_ENABLED = _JIT
_COMPILED = []
_PENDING = []            # Deferred functions, compiled by materialize()
_LOCK = threading.RLock()
_STATE = {'materialized': not _DEFERRED, 'guard': False, 'aot': None}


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


def jit_inline(fn):
    """:func:`jit`, and inlined into every compiled caller (numba's ``inline='always'``).

    For the small functions a step calls through a dispatch layer (the tyre models: the
    kernel calls ``axle_force_slope`` -> ``tyre_force_slope`` -> the model's
    ``force_slope``): each compiled call passes every array as seven machine words, returns
    its tuple through memory and checks an error status, and LLVM would not inline them
    itself; inlined, the tyre force is plain arithmetic inside the slip step (bench_physics
    A/B 1.25x). Inlining grows the callers' code and compile time: keep it to small leaf
    functions with few call sites (inlining the engine's torque too made the step slower).
    Called from Python, an inlined function is an ordinary compiled function.
    """
    return _compile(fn, nrt=False, inline=True)


def jit_alloc(fn):
    """:func:`jit` for a function that allocates arrays (numba's reference counting on)."""
    return _compile(fn, nrt=True)


def _njit(fn, nrt, inline=False):
    compiled = numba.njit(cache=True, nogil=True, error_model='numpy', _nrt=nrt,
                          inline='always' if inline else 'never')(fn)
    _COMPILED.append(compiled)
    return compiled


def _compile(fn, nrt, inline=False):
    if not _JIT:
        return fn
    with _LOCK:
        if _STATE['materialized']:
            return _njit(fn, nrt, inline)
        deferred = Deferred(fn, nrt, inline)
        _PENDING.append(deferred)
        return deferred


class Deferred:
    """A compiled function of a process that has the ahead-of-time compiled entries
    (:mod:`~vehicle_longdyn.physics.precompiled`): an entry they cover runs there, called from
    the main thread with arguments of exactly its signature; anything else (another thread:
    the entries hold the GIL, numba's code releases it) first compiles every function with
    numba (:func:`materialize`), which then replaces this object in the package's modules."""

    def __init__(self, fn, nrt, inline=False):
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self.nrt = nrt
        self.inline = inline
        self.dispatcher = None
        self.entry = precompiled.entry_of(fn.__module__, fn.__name__)

    def __call__(self, *args, **kwargs):
        # the entries hold the GIL: another thread than the main one gets numba's code
        if self.entry is not None and not kwargs and not _STATE['materialized'] \
                and threading.current_thread() is threading.main_thread():
            function = precompiled_function(self.entry)
            if function is not None and precompiled.arguments_match(self.entry, args):
                return function(*args)
        materialize()
        return self.dispatcher(*args, **kwargs)

    def __getattr__(self, name):       # numba's attributes (signatures, stats, ...)
        if name.startswith('__') or name in ('py_func', 'nrt', 'inline', 'dispatcher', 'entry'):
            raise AttributeError(name)
        materialize()
        return getattr(self.dispatcher, name)


def direct(fn, *args):
    """What a caller that calls ``fn(*args)`` many times on the same arrays should call.

    For a :class:`Deferred` with an ahead-of-time compiled entry, called from the main thread
    before numba is in use, with ``args`` of exactly the entry's signature: the entry itself
    (the check is made here once, not per call; keep the arrays). Otherwise numba's code
    (compiling on the first call, as :class:`Deferred` does), or ``fn`` when numba is off.
    """
    if not isinstance(fn, Deferred):
        return fn
    if fn.entry is not None and not _STATE['materialized'] \
            and threading.current_thread() is threading.main_thread():
        function = precompiled_function(fn.entry)
        if function is not None and precompiled.arguments_match(fn.entry, args):
            return function
    materialize()
    return fn.dispatcher


def precompiled_function(entry):
    """The ahead-of-time compiled function of ``entry``, or None when the installed module is
    missing, unloadable or was built from other sources (checked once per process)."""
    module = _STATE['aot']
    if module is None:
        module = precompiled.load(source_digest()) or False
        _STATE['aot'] = module
    return getattr(module, entry.name) if module else None


def compiled_by() -> str:
    """What runs the kernel in this process so far: ``'ahead-of-time'`` (the precompiled
    entries, numba not imported), ``'numba'`` or ``'python'`` (the JIT off)."""
    if not _JIT:
        return 'python'
    return 'numba' if _STATE['materialized'] or not _STATE['aot'] else 'ahead-of-time'


def numba_in_use() -> bool:
    """True if the package's compiled functions run numba's code now (numba imported and the
    JIT on: no compile of the whole package is started by calling one)."""
    return _JIT and _STATE['materialized']


def materialize() -> None:
    """Compile every function with numba from now on (imports numba; a no-op once done).

    The batch API calls it before it starts threads: numba's code releases the GIL, the
    ahead-of-time compiled entries do not.
    """
    global numba
    if _STATE['materialized']:
        return
    with _LOCK:
        if _STATE['materialized']:
            return
        import numba
        from numba.extending import typeof_impl

        @typeof_impl.register(Deferred)
        def _typeof_deferred(value, context):   # a reference someone kept: its dispatcher
            return numba.typeof(value.dispatcher, context.purpose)

        for deferred in _PENDING:
            deferred.dispatcher = _njit(deferred.py_func, deferred.nrt, deferred.inline)
        for name, module in list(sys.modules.items()):
            if name.split('.', 1)[0] != 'vehicle_longdyn' or module is None:
                continue
            for attr, value in list(vars(module).items()):
                if isinstance(value, Deferred):
                    setattr(module, attr, value.dispatcher)
        _STATE['materialized'] = True
        if _STATE['guard']:
            guard_cache()


class Layout:
    """Named slots of one packed vector, allocated in the order the components ask."""

    def __init__(self, what: str):
        self.what = what
        self._names = []
        self._taken = set()      # the same names: a block of 1024 checked in O(1) each

    def allocate(self, owner: str, *names: str):
        """Reserve one slot per name for ``owner``; return the index (one name) or indices."""
        start = len(self._names)
        for name in names:
            full = f'{owner}.{name}'
            if full in self._taken:
                raise ValueError(f'{self.what} slot {full!r} is allocated twice')
            self._names.append(full)
            self._taken.add(full)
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


def source_digest() -> str:
    """SHA-256 of the physics package's sources and the slot layout frozen into compiled code."""
    root = pathlib.Path(__file__).resolve().parent
    digest = hashlib.sha256()
    digest.update(repr((PARAMS.names, STATE.names)).encode())   # the layout frozen in the code
    for path in sorted(root.rglob('*.py')):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_stamp(source_dir, physics: str | None = None) -> str:
    """What numba's cached code of the modules in ``source_dir`` was compiled from: the
    physics package's :func:`source_digest` (every compiled function embeds the physics it
    calls), and for a directory outside the physics package (the driver, the nodes) the
    sources of that directory too. numba re-checks only the file that defines a function,
    while a function inlines and embeds what it calls from its sibling modules (the driver's
    loop calls ``driver/interp.py``): a change of any of them must drop the code.
    ``physics``: the :func:`source_digest` if known."""
    root = pathlib.Path(__file__).resolve().parent
    folder = pathlib.Path(source_dir).resolve()
    physics = source_digest() if physics is None else physics
    if folder == root or root in folder.parents:
        return physics
    digest = hashlib.sha256(physics.encode())
    for path in sorted(folder.glob('*.py')):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def guard_cache() -> None:
    """Drop numba's cached code of the package's compiled modules if what it was compiled
    from changed (:func:`cache_stamp`): the physics sources or layout, or for compiled code
    outside the physics package, the sources of its own directory."""
    if not _JIT:
        return
    if not _STATE['materialized']:     # done when numba is imported (materialize)
        _STATE['guard'] = True
        return
    root = pathlib.Path(__file__).resolve().parent
    physics_stems = {path.stem for path in root.rglob('*.py')}
    physics = source_digest()
    # compiled code elsewhere (the driver loop) embeds the physics too: guard it as well
    folders = {}
    for fn in _COMPILED:
        try:
            folder = pathlib.Path(fn._cache._cache_path)
        except AttributeError:   # a numba without the attribute: nothing to guard
            continue
        folders.setdefault(folder, pathlib.Path(fn.py_func.__code__.co_filename).parent)
    for folder, source_dir in folders.items():
        mark = folder / 'vehicle_longdyn_physics.stamp'
        try:
            stamp = cache_stamp(source_dir, physics)
            if mark.is_file() and mark.read_text() == stamp:
                continue
            stems = physics_stems | {path.stem for path in source_dir.glob('*.py')}
            for item in folder.glob('*.nb[ic]'):
                if item.name.split('.', 1)[0] in stems:
                    item.unlink()
            folder.mkdir(parents=True, exist_ok=True)
            mark.write_text(stamp)
        except OSError:          # a read-only install: numba falls back to its own checks
            continue
