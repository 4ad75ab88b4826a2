"""A binary min-heap on parallel numpy arrays, for compiled searches (keys float64, items int64)."""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["heap_pop", "heap_push", "heap_push_grow"]


@nb.njit(cache=True, inline="always")
def heap_push(keys, items, size, key, item):  # pragma: no cover - compiled
    """Push ``item`` with ``key``; the caller sizes the arrays for the most pushes it can make."""
    i = size[0]
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= key:
            break
        keys[i] = keys[p]
        items[i] = items[p]
        i = p
    keys[i] = key
    items[i] = item
    size[0] += 1


@nb.njit(cache=True)
def heap_push_grow(keys, items, size, key, item):  # pragma: no cover - compiled
    """:func:`heap_push` for searches without a bound on their pushes: doubles the arrays when
    full and returns them (``keys, items = heap_push_grow(...)``)."""
    n = size[0]
    if n == keys.shape[0]:
        k2 = np.empty(2 * n + 64, np.float64)
        i2 = np.empty(2 * n + 64, np.int64)
        k2[:n] = keys[:n]
        i2[:n] = items[:n]
        keys, items = k2, i2
    heap_push(keys, items, size, key, item)
    return keys, items


@nb.njit(cache=True)
def heap_pop(keys, items, size):  # pragma: no cover - compiled
    """Remove and return ``(key, item)`` of the smallest key. The heap must not be empty."""
    n = size[0] - 1
    top_k, top_i = keys[0], items[0]
    last_k, last_i = keys[n], items[n]
    size[0] = n
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and keys[c + 1] < keys[c]:
            c += 1
        if keys[c] >= last_k:
            break
        keys[i] = keys[c]
        items[i] = items[c]
        i = c
    if n > 0:
        keys[i] = last_k
        items[i] = last_i
    return top_k, top_i
