"""The cache lines already counted, remembered by the content of the coordinates they were
counted from: fetches of one texture at the same coordinates count the same lines, whichever
draw or entry made them.

A reproduction counted the same lines again and again: four fetches of one shader at one
coordinate (four entries of equal values), and one pass evaluated for several rows (the
bilateral upsample of each SSAO row: other AO values, the same coordinates). Their counts were
56% of the line kernel's time. A key holds the arrays' shapes and types and two independent
64-bit digests of their bytes (``gpusim.units.same_content.digest``), and the texture's
geometry, filter, line size and tile: what the count depends on. The counts kept are read-only
and at most ``KEPT_BYTES`` in all, the least recently used given up first.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

KEPT_BYTES = 32 << 20  # 64 MB kept 255 of 541 counts in a reproduction, 32 MB 238

_KEPT: OrderedDict[tuple, tuple] = OrderedDict()
_kept_bytes = 0


def recall(key: tuple):
    """The counts kept under ``key``, else None."""
    got = _KEPT.get(key)
    if got is not None:
        _KEPT.move_to_end(key)
    return got


def keep(key: tuple, counts: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Keep ``counts`` (made read-only) under ``key``; returns them."""
    global _kept_bytes
    for a in counts:
        a.setflags(write=False)
    size = sum(a.nbytes for a in counts)
    if size > KEPT_BYTES:
        return counts
    _KEPT[key] = counts
    _kept_bytes += size
    while _kept_bytes > KEPT_BYTES:
        _, old = _KEPT.popitem(last=False)
        _kept_bytes -= sum(a.nbytes for a in old)
    return counts


def forget() -> None:
    """Drop every count kept."""
    global _kept_bytes
    _KEPT.clear()
    _kept_bytes = 0
