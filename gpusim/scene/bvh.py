"""The bounding-volume hierarchy the ray tracers traverse (``gpusim.scene.raytrace.ray_hit``).

Built over a triangulated scene (``gpusim.scene.tessellate``) with binned SAH splits
(``SAH_BINS`` bins; an object median where SAH cannot split) down to ``LEAF_TRIANGLES``
triangles a leaf; the triangles are reordered leaf by leaf and stored as vertex 0 and two edges,
as the Moller-Trumbore test reads them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gpusim.shader.jit import njit

from gpusim.scene.tessellate import Triangles

LEAF_TRIANGLES = 4
SAH_BINS = 16


@dataclass(frozen=True, eq=False)
class Bvh:
    """A bounding-volume hierarchy over triangles reordered leaf by leaf.

    Node ``k`` bounds ``[lo[k], hi[k]]``; an interior node (``count[k] == 0``) has children
    ``child[k]`` and ``child[k] + 1``, the first on the low side of axis ``split[k]`` (rays visit
    the near child first); a leaf holds triangles ``first[k] .. first[k] + count[k]``
    of ``v0``/``e1``/``e2`` (vertex 0 and the two edges from it), whose original indices are
    ``index``."""

    lo: np.ndarray
    hi: np.ndarray
    child: np.ndarray
    first: np.ndarray
    count: np.ndarray
    split: np.ndarray
    v0: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    index: np.ndarray

    @property
    def triangles(self) -> int:
        return len(self.index)



@njit(cache=True)
def _area(lo, hi):
    dx, dy, dz = max(hi[0] - lo[0], 0.0), max(hi[1] - lo[1], 0.0), max(hi[2] - lo[2], 0.0)
    return dx * dy + dy * dz + dz * dx


@njit(cache=True)
def _bound_node(node, start, end, order, tlo, thi, cen, lo, hi, clo, chi):
    """Node ``node``'s box (``lo``/``hi``) over triangles ``order[start:end]`` and the box of
    their centroids (``clo``/``chi``)."""
    for c in range(3):
        lo[node, c], hi[node, c] = np.inf, -np.inf
        clo[c], chi[c] = np.inf, -np.inf
    for k in range(start, end):
        t = order[k]
        for c in range(3):
            lo[node, c] = min(lo[node, c], tlo[t, c])
            hi[node, c] = max(hi[node, c], thi[t, c])
            clo[c] = min(clo[c], cen[t, c])
            chi[c] = max(chi[c], cen[t, c])


@njit(cache=True)
def _bin_of(t, axis, cen, clo, scale, bins):
    """The SAH bin of triangle ``t``'s centroid along ``axis``."""
    return min(int((cen[t, axis] - clo[axis]) * scale), bins - 1)


@njit(cache=True)
def _fill_bins(axis, start, end, order, tlo, thi, cen, clo, scale, blo, bhi, bcount):
    """Count and bound the triangles of each bin along ``axis``."""
    bins = bcount.shape[0]
    for b in range(bins):
        bcount[b] = 0
        for c in range(3):
            blo[b, c], bhi[b, c] = np.inf, -np.inf
    for k in range(start, end):
        t = order[k]
        b = _bin_of(t, axis, cen, clo, scale, bins)
        bcount[b] += 1
        for c in range(3):
            blo[b, c] = min(blo[b, c], tlo[t, c])
            bhi[b, c] = max(bhi[b, c], thi[t, c])


@njit(cache=True)
def _grow(acc_lo, acc_hi, blo, bhi, b):
    """The running box ``acc`` grown by bin ``b``'s."""
    for c in range(3):
        acc_lo[c] = min(acc_lo[c], blo[b, c])
        acc_hi[c] = max(acc_hi[c], bhi[b, c])


@njit(cache=True)
def _cheapest_bin(blo, bhi, bcount, right_area, right_count, acc_lo, acc_hi):
    """(SAH cost, last bin of the left side) of the cheapest split between the filled bins that
    leaves neither side empty; (inf, -1) if none does."""
    bins = bcount.shape[0]
    acc_lo[:], acc_hi[:] = np.inf, -np.inf
    total = 0
    for b in range(bins - 1, 0, -1):
        total += bcount[b]
        _grow(acc_lo, acc_hi, blo, bhi, b)
        right_area[b] = _area(acc_lo, acc_hi)
        right_count[b] = total
    acc_lo[:], acc_hi[:] = np.inf, -np.inf
    total = 0
    best_cost, best_bin = np.inf, -1
    for b in range(bins - 1):
        total += bcount[b]
        _grow(acc_lo, acc_hi, blo, bhi, b)
        if total == 0 or right_count[b + 1] == 0:
            continue
        cost = total * _area(acc_lo, acc_hi) + right_count[b + 1] * right_area[b + 1]
        if cost < best_cost:
            best_cost, best_bin = cost, b
    return best_cost, best_bin


@njit(cache=True)
def _sah_split(start, end, order, tlo, thi, cen, clo, chi, blo, bhi, bcount, right_area,
               right_count, acc_lo, acc_hi):
    """(axis, last bin of the left side) of the binned-SAH split of ``order[start:end]``
    over the three centroid axes, the first axis winning a tie; (-1, -1) if none splits."""
    bins = bcount.shape[0]
    best_cost, best_axis, best_bin = np.inf, -1, -1
    for axis in range(3):
        extent = chi[axis] - clo[axis]
        if not extent > 0.0:
            continue
        _fill_bins(axis, start, end, order, tlo, thi, cen, clo, bins / extent, blo, bhi, bcount)
        cost, b = _cheapest_bin(blo, bhi, bcount, right_area, right_count, acc_lo, acc_hi)
        if cost < best_cost:
            best_cost, best_axis, best_bin = cost, axis, b
    return best_axis, best_bin


@njit(cache=True)
def _partition(start, end, order, cen, clo, chi, axis, last_bin, bins):
    """Reorder ``order[start:end]`` so that the triangles of bins up to ``last_bin`` along
    ``axis`` come first; the index where the right side begins."""
    scale = bins / (chi[axis] - clo[axis])
    i, j = start, end - 1
    while i <= j:
        if _bin_of(order[i], axis, cen, clo, scale, bins) <= last_bin:
            i += 1
        else:
            order[i], order[j] = order[j], order[i]
            j -= 1
    return i


@njit(cache=True)
def _median_split(start, end, order, cen, clo, chi):
    """The fallback split: ``order[start:end]`` sorted (stably) by centroid on the longest
    centroid axis, cut at the middle; (axis, middle index)."""
    axis = 0
    for c in range(1, 3):
        if chi[c] - clo[c] > chi[axis] - clo[axis]:
            axis = c
    m = end - start
    seg = order[start:end].copy()
    keys = np.empty(m)
    for k in range(m):
        keys[k] = cen[seg[k], axis]
    srt = np.argsort(keys, kind="mergesort")
    for k in range(m):
        order[start + k] = seg[srt[k]]
    return axis, (start + end) // 2


@njit(cache=True)
def _build_kernel(tlo, thi, cen, leaf, bins):
    """Binned-SAH BVH build over triangle bounds ``tlo``/``thi`` and centroids ``cen``; a split
    that leaves one side empty falls back to the object median on the longest centroid axis.
    Nodes are built from a stack of (node, start, end); each interior node's two children are
    allocated side by side."""
    n = tlo.shape[0]
    cap = max(1, 2 * n)
    lo, hi = np.empty((cap, 3)), np.empty((cap, 3))
    child, first = np.zeros(cap, np.int64), np.zeros(cap, np.int64)
    count, split = np.zeros(cap, np.int64), np.zeros(cap, np.int64)
    order = np.arange(n)
    stack = np.empty((cap, 3), np.int64)
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, 0, n
    sp, nodes = 1, 1
    blo, bhi, bcount = np.empty((bins, 3)), np.empty((bins, 3)), np.zeros(bins, np.int64)
    right_area, right_count = np.empty(bins), np.zeros(bins, np.int64)
    acc_lo, acc_hi, clo, chi = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    while sp > 0:
        sp -= 1
        node, start, end = stack[sp, 0], stack[sp, 1], stack[sp, 2]
        _bound_node(node, start, end, order, tlo, thi, cen, lo, hi, clo, chi)
        if end - start <= leaf:
            first[node], count[node] = start, end - start
            continue
        axis, last_bin = _sah_split(start, end, order, tlo, thi, cen, clo, chi, blo, bhi, bcount,
                                    right_area, right_count, acc_lo, acc_hi)
        mid = start
        split[node] = max(axis, 0)
        if axis >= 0:
            mid = _partition(start, end, order, cen, clo, chi, axis, last_bin, bins)
        if mid <= start or mid >= end:
            split[node], mid = _median_split(start, end, order, cen, clo, chi)
        child[node] = nodes
        stack[sp, 0], stack[sp, 1], stack[sp, 2] = nodes, start, mid
        stack[sp + 1, 0], stack[sp + 1, 1], stack[sp + 1, 2] = nodes + 1, mid, end
        sp += 2
        nodes += 2
    return lo[:nodes], hi[:nodes], child[:nodes], first[:nodes], count[:nodes], split[:nodes], order


def build_bvh(tris: Triangles) -> Bvh:
    """The BVH of a triangulated scene (any count, including none)."""
    p = np.ascontiguousarray(tris.positions, np.float64).reshape(-1, 3, 3)
    if len(p) == 0:
        z3, z1 = np.zeros((0, 3)), np.zeros(0, np.int64)
        zi = np.zeros(1, np.int64)
        return Bvh(np.zeros((1, 3)), np.zeros((1, 3)) - 1.0, zi, zi, zi, zi, z3, z3, z3, z1)
    lo, hi, child, first, count, split, order = _build_kernel(p.min(axis=1), p.max(axis=1),
                                                       p.mean(axis=1), LEAF_TRIANGLES,
                                                       SAH_BINS)
    q = p[order]
    return Bvh(lo, hi, child, first, count, split, np.ascontiguousarray(q[:, 0]),
               np.ascontiguousarray(q[:, 1] - q[:, 0]), np.ascontiguousarray(q[:, 2] - q[:, 0]),
               order.astype(np.int64))
