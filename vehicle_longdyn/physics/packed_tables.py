"""A config's tables packed once per distinct inputs (issue 13).

``pack`` runs on every ``drive_cycle`` / ``simulate`` call, and the tables it packs (the BSFC
map's fuel flow, the motor map's losses, the full-load curve's cubic) are pure functions of
their parameter tuples, which a sweep rarely changes (it changes a mass, a drag coefficient):
:func:`exact_memo` builds each once per distinct exact bits of its inputs (``-0.0`` and
``0.0`` are different inputs) and hands out the same immutable values from then on, the last
:data:`KEPT` of each builder. FASTSim's Fusion: the fuel table 44 -> 14 us per pack.
"""

from __future__ import annotations

import array
import functools
import threading

KEPT = 16


def exact_memo(builder):
    """``builder(*sequences)`` (numbers -> a 1-D array of numbers) as a tuple of its values,
    memoized on the exact float64 bits of each argument's numbers.

    The builder must read its arguments only as float64 numbers (``np.asarray(x, float)``):
    then equal bits are equal inputs. Arguments that are not tuples or lists of numbers (a
    config's tables are tuples) are not memoized (the builder runs; its error, if any, is
    raised as before).
    """
    cache = {}
    lock = threading.Lock()

    @functools.wraps(builder)
    def memo(*sequences):
        try:
            if not all(isinstance(seq, (tuple, list)) for seq in sequences):
                raise TypeError('not a tuple or list')
            key = tuple(array.array('d', seq).tobytes() for seq in sequences)
        except (TypeError, ValueError, OverflowError):
            return tuple(builder(*sequences))
        with lock:
            values = cache.get(key)
        if values is None:
            values = tuple(builder(*sequences))
            with lock:
                while len(cache) >= KEPT:
                    cache.pop(next(iter(cache)))
                cache[key] = values
        return values

    def cache_clear():
        with lock:
            cache.clear()

    memo.cache_clear = cache_clear
    memo.cache_size = lambda: len(cache)
    return memo
