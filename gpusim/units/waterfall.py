"""Constant waterfalling on Xenos.

An ALU instruction that reads a constant relative to a0 is issued once per distinct constant
its 64 lanes address: the vector is recirculated through the ALU for every extra distinct
register (hardware.md: an instruction whose relatively indexed constant differs across the lanes
is recirculated once per extra distinct constant). Constants indexed by aL are uniform across
the vector (the loop counter is the same for every lane) and never waterfall.
"""
from __future__ import annotations

import math

import numpy as np
from gpusim.shader.jit import njit

from gpusim.units.coverage import VECTOR_EDGE_PX, Coverage


def distinct_per_vector(index: np.ndarray, coverage: Coverage) -> np.ndarray:
    """Distinct constant registers addressed by the covered lanes of each shaded vector (a
    negative index addresses none)."""
    grid = distinct_per_block(index, coverage)
    return grid[coverage.blocks(VECTOR_EDGE_PX)]


def distinct_per_block(index: np.ndarray, coverage: Coverage) -> np.ndarray:
    """(blocks y, blocks x) grid of ``distinct_per_vector`` over every 8x8 block of the draw,
    shaded or not (a block without a covered lane: 0), so that a tile draw whose blocks are
    some of these takes its counts from the grid instead of counting again."""
    mask = coverage.mask
    index = np.ascontiguousarray(np.broadcast_to(index, (coverage.height, coverage.width)), np.int64)
    if mask is None:
        return _distinct_kernel(index, np.ones((1, 1), np.bool_), False, VECTOR_EDGE_PX)
    return _distinct_kernel(index, np.ascontiguousarray(mask, np.bool_), True, VECTOR_EDGE_PX)


STAMP_MAX_VALUE = 1 << 20  # [D] above this an index is counted by sorting, not by a stamp table


@njit(cache=True)
def _distinct_kernel(index, mask, masked, edge):
    """Per ``edge`` x ``edge`` block: the distinct non-negative values of ``index`` at its
    covered pixels (``mask`` when ``masked``). Constant indices are small, so a table stamped
    with the last block that saw each value counts them; larger values are sorted per block."""
    H, W = index.shape
    by, bx = (H + edge - 1) // edge, (W + edge - 1) // edge
    out = np.zeros((by, bx), np.int64)
    top = -1
    for y in range(H):
        for x in range(W):
            top = max(top, index[y, x])
    if top < 0:
        return out
    stamped = top < STAMP_MAX_VALUE
    stamp = np.full(top + 1 if stamped else 1, -1, np.int64)
    buf = np.empty(edge * edge, np.int64)
    for b in range(by):
        for a in range(bx):
            block = b * bx + a
            n = 0
            d = 0
            for y in range(b * edge, min((b + 1) * edge, H)):
                for x in range(a * edge, min((a + 1) * edge, W)):
                    c = index[y, x]
                    if c < 0 or (masked and not mask[y, x]):
                        continue
                    if stamped:
                        if stamp[c] != block:
                            stamp[c] = block
                            d += 1
                    else:
                        buf[n] = c
                        n += 1
            if n > 0:
                vals = np.sort(buf[:n])
                d = 1
                for i in range(1, n):
                    if vals[i] != vals[i - 1]:
                        d += 1
            out[b, a] = d
    return out


def recirculation_clk(extra_issues: int, simd_count: int, clk_per_instruction: int) -> int:
    """ALU clocks of ``extra_issues`` recirculated vector instructions spread over the SIMDs."""
    if extra_issues <= 0:
        return 0
    return math.ceil(extra_issues / simd_count) * clk_per_instruction
