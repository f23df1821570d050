"""Values built once per distinct exact bits of their inputs (issue 13): the package's one
exact-bits cache.

``pack`` runs on every ``drive_cycle`` / ``simulate`` call, and the tables it packs (the BSFC
map's fuel flow, the motor map's losses, the full-load curve's cubic) are pure functions of
their parameter tuples, which a sweep rarely changes (it changes a mass, a drag coefficient):
:func:`exact_memo` builds each once per distinct exact bits of its inputs (``-0.0`` and
``0.0`` are different inputs) and hands out the same read-only values from then on, the last
:data:`KEPT` of each builder. FASTSim's Fusion: the fuel table 44 -> 14 us per pack.
:class:`BitsCache` is the store under it, keyed on bytes the caller forms (the driver's source
tables key on the bytes of their input arrays).
"""

from __future__ import annotations

import functools
import os
import struct
import threading
import weakref
from typing import Callable, Hashable

import numpy as np

KEPT = 16
_MISSING = object()      # a key not stored (None is a value)


class BitsCache:
    """Values by a key of their inputs' exact bits (bytes, or tuples of bytes), the last
    ``kept`` stored (the oldest dropped first); safe to share between threads (two threads
    missing the same key both build it, the last one's value is kept, and no other key is
    dropped for it). Any value may be stored, ``None`` too."""

    def __init__(self, kept: int = KEPT):
        if isinstance(kept, bool) or not isinstance(kept, int) or kept < 1:
            raise ValueError(f'kept = {kept!r} is invalid: allowed an integer >= 1')
        self.kept = kept
        self._values = {}
        self._lock = threading.Lock()
        _CACHES.add(self)

    def get(self, key: Hashable, build: Callable[[], object]):
        """The value stored for ``key``, else ``build()`` (stored, then returned)."""
        with self._lock:
            value = self._values.get(key, _MISSING)
        if value is _MISSING:
            value = build()
            with self._lock:
                if key not in self._values:        # another thread may have stored it
                    while len(self._values) >= self.kept:
                        self._values.pop(next(iter(self._values)))
                self._values[key] = value
        return value

    def clear(self) -> None:
        with self._lock:
            self._values.clear()

    def __len__(self) -> int:
        return len(self._values)


_CACHES = weakref.WeakSet()      # every BitsCache, for the fork handler


def _after_fork_in_child() -> None:
    # a fork copies each lock as it was (held, if another thread was storing a value); the
    # child gets locks of its own (what is stored stays: under the lock the dictionary only
    # loses its oldest entries before it gains the new one)
    for cache in list(_CACHES):
        cache._lock = threading.Lock()


if hasattr(os, 'register_at_fork'):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def exact_memo(builder):
    """``builder(*sequences)`` (numbers -> a 1-D array of numbers) as a read-only float64
    array of its values (a view of the stored one: the components' :func:`pack` joins it with
    the other tables without a pass over Python numbers), memoized on the exact float64 bits
    of each argument's numbers (:class:`BitsCache`).

    The builder must read its arguments only as float64 numbers (``np.asarray(x, float)``):
    then equal bits are equal inputs. Arguments that are not tuples or lists of numbers (a
    config's tables are tuples) are not memoized (the builder runs; its error, if any, is
    raised as before).
    """
    cache = BitsCache(KEPT)

    @functools.wraps(builder)
    def memo(*sequences):
        try:
            if not all(isinstance(seq, (tuple, list)) for seq in sequences):
                raise TypeError('not a tuple or list')
            key = tuple(struct.pack(f'{len(seq)}d', *seq) for seq in sequences)
        except (TypeError, ValueError, OverflowError, struct.error):
            return _frozen(builder(*sequences))
        return cache.get(key, lambda: _frozen(builder(*sequences))).view()

    memo.cache_clear = cache.clear
    memo.cache_size = cache.__len__
    return memo


def _frozen(values) -> np.ndarray:
    """``values`` as a new read-only 1-D float64 array."""
    out = np.array(values, dtype=np.float64).reshape(-1)
    out.flags.writeable = False
    return out
