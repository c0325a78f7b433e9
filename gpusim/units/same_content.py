"""Arrays known by their content: a digest of the bytes, and one array for equal contents.

A reproduction holds many runs whose fetch coordinates are equal: the bilateral upsample of
each SSAO row reads other AO values at the same coordinates, and its rows' runs live together
(six runs of four 720p entries: 197 MB of coordinates at the peak). ``shared`` hands back the
array a live run already holds when the contents are equal, bit for bit, so those runs hold one
copy; the arrays it hands out are read-only, and their digest is remembered while they live
(the line counting keys its memo by the same digest: ``gpusim.units.line_memo``).
"""
from __future__ import annotations

import weakref

import numpy as np
from gpusim.shader.jit import njit

_BY_CONTENT: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_DIGESTS: dict[int, tuple[weakref.ref, tuple]] = {}


@njit(cache=True)
def _digest_words(words):
    """Two 64-bit digests of ``words`` (uint32): four multiply-xor lanes each, combined with
    the length, with different odd multipliers and seeds."""
    a = np.empty(4, np.uint64)
    b = np.empty(4, np.uint64)
    for k in range(4):
        a[k] = np.uint64(0x9E3779B97F4A7C15) * np.uint64(k + 1)
        b[k] = np.uint64(0xC2B2AE3D27D4EB4F) * np.uint64(k + 3)
    ma = np.uint64(0x100000001B3)
    mb = np.uint64(0xFF51AFD7ED558CCD)
    n = words.size
    full = n - n % 4
    for i in range(0, full, 4):
        for k in range(4):
            w = np.uint64(words[i + k])
            a[k] = (a[k] ^ w) * ma
            b[k] = (b[k] ^ (w + np.uint64(k))) * mb
    for i in range(full, n):
        w = np.uint64(words[i])
        a[0] = (a[0] ^ w) * ma
        b[0] = (b[0] ^ w) * mb
    ha = np.uint64(n)
    hb = np.uint64(n) * np.uint64(0x2545F4914F6CDD1D)
    for k in range(4):
        ha = (ha ^ a[k] ^ (a[k] >> np.uint64(29))) * mb
        hb = (hb ^ b[k] ^ (b[k] >> np.uint64(31))) * ma
    return ha, hb


def _bytes(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).reshape(-1).view(np.uint8)


def digest(a: np.ndarray) -> tuple:
    """(shape, dtype, two 64-bit digests of the bytes) of ``a``: equal for arrays of equal
    content (remembered for an array ``shared`` handed out, while it lives)."""
    known = _DIGESTS.get(id(a))
    if known is not None and known[0]() is a:
        return known[1]
    raw = _bytes(a)
    pad = (-raw.size) % 4
    if pad:
        raw = np.concatenate([raw, np.zeros(pad, np.uint8)])
    ha, hb = _digest_words(raw.view(np.uint32))
    return np.shape(a), a.dtype.str, int(ha), int(hb)


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a is b or np.array_equal(_bytes(a), _bytes(b))


def shared(arrays: list[np.ndarray]) -> list[np.ndarray]:
    """``arrays`` with each replaced by the live array ``shared`` handed out before whose bytes,
    shape and type equal its own, or by an earlier one of ``arrays`` equal to it; read-only, all.
    A new one that is a view into a larger array (a kernel writes every fetch entry into one) is
    copied out of it when the new ones do not cover it all, so that the entries given up free
    their memory."""
    picked: dict[tuple, np.ndarray] = {}
    fresh: list[tuple[tuple, np.ndarray]] = []
    out = []
    for a in arrays:
        key = digest(a)
        have = picked.get(key)
        if have is None or not _equal(have, a):
            live = _BY_CONTENT.get(key)
            have = live if live is not None and _equal(live, a) else a
            if have is a and not any(a is f for _, f in fresh):
                fresh.append((key, a))
            picked[key] = have
        out.append(have)
    held: dict[int, int] = {}
    for _, a in fresh:
        if isinstance(a.base, np.ndarray):
            held[id(a.base)] = held.get(id(a.base), 0) + a.nbytes
    kept: dict[int, np.ndarray] = {}
    for key, a in fresh:
        part = isinstance(a.base, np.ndarray) and held[id(a.base)] < a.base.nbytes
        kept[id(a)] = a.copy() if part else a
        _remember(key, kept[id(a)])
    return [kept.get(id(a), a) for a in out]


def _remember(key: tuple, a: np.ndarray) -> None:
    a.setflags(write=False)
    _BY_CONTENT[key] = a
    k = id(a)
    _DIGESTS[k] = (weakref.ref(a, lambda _, k=k: _DIGESTS.pop(k, None)), key)
