"""A binary min-heap on parallel numpy arrays, for compiled searches (keys float64, items int64)."""

from __future__ import annotations

import numba as nb

__all__ = ["heap_pop", "heap_push"]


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
