"""Texture units: fetch rate by format and filter, and the cache lines a vector's fetch touches.

Rate: ``tex_filtered_per_clk`` texels per clock for point or bilinear fetches of formats up to
32bpp; a 64bpp texel takes an extra phase (``tex_wide_rate_factor``), 128bpp two; a trilinear
fetch of a mip-mapped texture two bilinear samples (``tex_trilinear_rate_factor``). A
mip-mapped texture's coordinates are those of the level read, in one space for all its levels
(``gpusim.shader.mips.atlas``, ``line_binding``).
Addresses: textures are stored in square tiles of ``tex_tile_texels`` (32x32 on Xenos), tiles in
row-major order and texels row-major inside a tile. A fetch of a 64-pixel vector touches the
distinct cache lines of its lanes' texels (1 texel point, 2x2 bilinear); the units take
``tex_lines_per_clk`` lines a clock, so a scattered fetch costs more than its texel count.
"""
from __future__ import annotations

import math

import numpy as np
from gpusim.shader.jit import njit

from gpusim.shader import mips
from gpusim.shader.formats import Format
from gpusim.shader.ir import TextureBinding
from gpusim.units import line_memo, same_content
from gpusim.units.coverage import VECTOR_EDGE_PX, Coverage


def rate_factor(fmt: Format, wide_factor: float) -> float:
    """Fraction of the 32bpp fetch rate a format achieves."""
    phases = max(1, fmt.bits_per_texel // 32)
    return wide_factor ** math.log2(phases) if phases > 1 else 1.0


def blends_levels(op) -> bool:
    """A trilinear fetch of a texture with more than one level: two bilinear samples a texel."""
    return op.filter == "trilinear" and op.texture is not None and op.texture.levels > 1


def op_rate_factor(op, wide_factor: float, trilinear_factor: float) -> float:
    """Fraction of the 32bpp bilinear rate a fetch op achieves: its format's (``rate_factor``),
    times ``trilinear_factor`` when it blends two levels (``blends_levels``)."""
    f = rate_factor(op.texture.format, wide_factor)
    return f * trilinear_factor if blends_levels(op) else f


def line_binding(tex: TextureBinding) -> TextureBinding:
    """The binding whose texel space a fetch's recorded coordinates are in: the texture, or for
    a mip-mapped one the space its levels lie in (``mips.atlas``)."""
    return tex if tex.levels == 1 else mips.atlas(tex)[0]


def fetch_clk(lanes: int, rate_per_clk: float, factor: float) -> int:
    if lanes <= 0:
        return 0
    return math.ceil(lanes / (rate_per_clk * factor))


def texture_bytes(tex: TextureBinding) -> int:
    """Compulsory traffic of reading a texture once (every level of a mip-mapped one)."""
    if tex.levels > 1:
        return mips.level_bytes(tex)
    return tex.width * tex.height * tex.format.bytes_per_texel


def sampled_rect(u: np.ndarray, v: np.ndarray, filt: str, tex: TextureBinding,
                 mask: np.ndarray | None = None) -> tuple[int, int, int, int] | None:
    """The texel rectangle (x0, x1, y0, y1, inclusive, edge-clamped) that holds every texel one
    fetch reads at texel-space coordinates ``u``, ``v`` over the covered pixels (``mask``, when
    it has their shape), the filter's footprint included (bilinear: the 2x2 around each
    coordinate). Coordinates are read as the address unit reads them (``_texel_floor``: NaN and
    -inf as 0, +inf as the size). None: no pixel covered."""
    tex = line_binding(tex)
    u, v = np.asarray(u), np.asarray(v)
    if mask is not None and u.shape == mask.shape and v.shape == mask.shape:
        u, v = u[mask], v[mask]
    if u.size == 0 or v.size == 0:
        return None
    half, reach = (0.5, 1) if filt in ("bilinear", "trilinear") else (0.0, 0)

    def span(c: np.ndarray, size: int) -> tuple[int, int]:
        c = np.nan_to_num(c.astype(np.float64), nan=0.0, neginf=0.0, posinf=float(size))
        lo, hi = float(np.min(c)), float(np.max(c))
        f_lo = min(max(math.floor(lo - half), -1), size)
        f_hi = min(max(math.floor(hi - half), -1), size)
        return min(max(f_lo, 0), size - 1), min(max(f_hi + reach, 0), size - 1)

    x0, x1 = span(u, tex.width)
    y0, y1 = span(v, tex.height)
    return x0, x1, y0, y1


def sampled_texels(rects: list[tuple[int, int, int, int]], taps: int) -> int:
    """Texels a draw's fetches of one texture can read without their addresses: the bounding
    rectangle of the fetches' ``rects`` (``sampled_rect``), and never more than the ``taps``
    the fetches make (a half-resolution pass point-sampling a full-resolution texture once a
    pixel reads a quarter of its texels, however far apart)."""
    if not rects or taps <= 0:
        return 0
    x0, y0 = min(r[0] for r in rects), min(r[2] for r in rects)
    x1, y1 = max(r[1] for r in rects), max(r[3] for r in rects)
    return min((x1 - x0 + 1) * (y1 - y0 + 1), taps)


def tiled_address(x: np.ndarray, y: np.ndarray, width: int, bytes_per_texel: int, tile: int) -> np.ndarray:
    tiles_x = -(-width // tile)
    t = (y // tile) * tiles_x + (x // tile)
    return (t * tile * tile + (y % tile) * tile + (x % tile)) * bytes_per_texel


def lines_per_vector(u: np.ndarray, v: np.ndarray, tex: TextureBinding, filt: str,
                     coverage: Coverage, line_bytes: int, tile: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct cache lines each shaded vector's fetch touches, and the distinct lines over the draw.

    ``u``, ``v`` are the texel-space coordinates of every pixel of the draw (height, width), as the
    evaluated shader computed them. Lanes past the draw's edge repeat the edge lanes' addresses;
    uncovered lanes of a partly covered vector are counted as if they fetched (an overestimate).
    The draw is counted as the one tile of ``lines_per_tile`` that holds all of it.
    """
    h, w = np.shape(u)
    whole = VECTOR_EDGE_PX * max(1, -(-max(h, w) // VECTOR_EDGE_PX))
    none = np.zeros(0, np.int64)
    return lines_per_tile(u, v, tex, filt, coverage, line_bytes, tile, whole).get((0, 0), (none, none))


@njit(cache=True, inline="always")
def _texel_floor(c, size, half):
    """``floor(c - half)`` of one coordinate as the address unit sees it, clamped to [-1, size]
    (what the edge clamp of every tap leaves the same): NaN and -inf read as 0 and +inf as
    ``size`` (as ``np.nan_to_num`` gives them), and a huge finite value saturates instead of
    overflowing the integer conversion."""
    f = np.float64(c)
    if np.isnan(f):
        f = 0.0
    f = np.floor(f - half)
    if f < -1.0:
        return -1
    if f > size:
        return size
    return np.int64(f)


@njit(cache=True)
def _line_shift(line_bytes):
    """log2 of ``line_bytes`` when it is a power of two (a shift finds the line), else -1 (a
    divide does)."""
    if line_bytes <= 0 or line_bytes & (line_bytes - 1) != 0:
        return -1
    shift = 0
    while (1 << shift) < line_bytes:
        shift += 1
    return shift


@njit(cache=True)
def _layout_bytes(width, height, bpt, tile):
    """The tiled address split into a row part and a column part: ``row[y] + col[x]`` is the
    byte address of texel (x, y) (``tiled_address``), so a tap costs two lookups and an add."""
    tiles_x = (width + tile - 1) // tile
    col = np.empty(width, np.int64)
    for x in range(width):
        col[x] = ((x // tile) * tile * tile + x % tile) * bpt
    row = np.empty(height, np.int64)
    for y in range(height):
        row[y] = ((y // tile) * tiles_x * tile * tile + (y % tile) * tile) * bpt
    return row, col


@njit(cache=True)
def _floor_coords(u, v, width, height, half, reach):
    """Each pixel's first footprint texel (``_texel_floor`` of u and v), and the texel rectangle
    every footprint lies in (x0, x1, y0, y1, edge-clamped) so the line bookkeeping spans only
    the lines the draw can touch."""
    H, W = u.shape
    x_lo = np.empty((H, W), np.int32)
    y_lo = np.empty((H, W), np.int32)
    xmin, xmax, ymin, ymax = width - 1, 0, height - 1, 0
    for py in range(H):
        for px in range(W):
            x0 = _texel_floor(u[py, px], width, half)
            y0 = _texel_floor(v[py, px], height, half)
            x_lo[py, px] = x0
            y_lo[py, px] = y0
            xmin = min(xmin, max(x0, 0))
            xmax = max(xmax, min(x0 + reach, width - 1))
            ymin = min(ymin, max(y0, 0))
            ymax = max(ymax, min(y0 + reach, height - 1))
    if xmin > xmax or ymin > ymax:
        xmin, xmax, ymin, ymax = 0, 0, 0, 0
    return x_lo, y_lo, xmin, xmax, ymin, ymax


@njit(cache=True)
def _tile_lines_kernel(u, v, live, edge, bilinear, width, height, bpt, tile, line_bytes, tile_px):
    """Per live 8x8 block (vector): the distinct cache lines of its lanes' footprints, for every
    ``tile_px`` tile of the draw at once: the per-vector counts in tile order (tiles row-major,
    blocks row-major inside each), each tile's block offsets, and each tile's distinct lines
    (sorted) with their offsets.

    ``u``, ``v`` are the raw coordinates (any float type, NaN and infinities included). A tap's
    line is ``(row[y] + col[x]) >> shift`` (``_layout_bytes``; a divide when the line size is not
    a power of two). ``block_stamp[line - first]`` holds the last block and ``tile_stamp`` the
    last tile that touched the line (-1: never), so a line counts once per block and is listed
    once per tile."""
    H, W = u.shape
    by, bx = live.shape
    per_tile = tile_px // edge
    ty, tx = (by + per_tile - 1) // per_tile, (bx + per_tile - 1) // per_tile
    taps = 4 if bilinear else 1
    half = 0.5 if bilinear else 0.0
    row, col = _layout_bytes(width, height, bpt, tile)
    x_lo, y_lo, xmin, xmax, ymin, ymax = _floor_coords(u, v, width, height, half, 1 if bilinear else 0)
    shift = _line_shift(line_bytes)
    lo_b, hi_b = row[ymin] + col[xmin], row[ymax] + col[xmax]  # both parts grow with x and y
    first = lo_b >> shift if shift >= 0 else lo_b // line_bytes
    last = hi_b >> shift if shift >= 0 else hi_b // line_bytes
    span = last - first + 1
    block_stamp = np.full(span, -1, np.int32)
    tile_stamp = np.full(span, -1, np.int32)
    n_live = 0
    for b in range(by):
        for a in range(bx):
            n_live += 1 if live[b, a] else 0
    per_vector = np.empty(n_live, np.int64)
    vec_off = np.zeros(ty * tx + 1, np.int64)
    lines = np.empty(min(n_live * edge * edge * taps, ty * tx * span), np.int64)  # a tile lists a line once
    line_off = np.zeros(ty * tx + 1, np.int64)
    k = 0
    n = 0
    for tj in range(ty):
        for ti in range(tx):
            t_id = tj * tx + ti
            start = n
            for b in range(tj * per_tile, min((tj + 1) * per_tile, by)):
                for a in range(ti * per_tile, min((ti + 1) * per_tile, bx)):
                    if not live[b, a]:
                        continue
                    distinct = 0
                    last = -1  # the line of the previous tap, already counted for this block
                    for j in range(edge):
                        py = min(b * edge + j, H - 1)
                        for i in range(edge):
                            px = min(a * edge + i, W - 1)
                            x0, y0 = x_lo[py, px], y_lo[py, px]
                            ca = col[min(max(x0, 0), width - 1)]
                            ra = row[min(max(y0, 0), height - 1)]
                            if bilinear:
                                cb = col[min(x0 + 1, width - 1)]
                                rb = row[min(y0 + 1, height - 1)]
                            else:
                                cb, rb = ca, ra
                            for t in range(taps):
                                addr = (rb if t >> 1 else ra) + (cb if t & 1 else ca)
                                line = addr >> shift if shift >= 0 else addr // line_bytes
                                if line == last:
                                    continue
                                last = line
                                idx = line - first
                                if block_stamp[idx] != k:
                                    block_stamp[idx] = k
                                    distinct += 1
                                    if tile_stamp[idx] != t_id:
                                        tile_stamp[idx] = t_id
                                        lines[n] = line
                                        n += 1
                    per_vector[k] = distinct
                    k += 1
            vec_off[t_id + 1] = k
            lines[start:n] = np.sort(lines[start:n])
            line_off[t_id + 1] = n
    return per_vector, vec_off, lines[:n].copy(), line_off


def _float_coords(c) -> np.ndarray:
    """Coordinates as the kernel takes them: a contiguous float32 or float64 array, not copied
    when it already is one (NaN and infinities are the kernel's to read)."""
    c = np.asarray(c)
    if c.dtype not in (np.float32, np.float64):
        c = c.astype(np.float64)
    return np.ascontiguousarray(c)


def lines_per_tile(u: np.ndarray, v: np.ndarray, tex: TextureBinding, filt: str,
                   coverage: Coverage, line_bytes: int, tile: int,
                   tile_px: int) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]:
    """``lines_per_vector`` of each ``tile_px`` tile draw of a full-screen draw, in one pass:
    (tile row, tile column) -> (per-vector lines, distinct lines), equal to calling
    ``lines_per_vector`` on each tile's rectangle (``tile_px`` a multiple of the vector edge,
    so every vector lies inside one tile)."""
    if tile_px % VECTOR_EDGE_PX:
        raise ValueError(f"tile_px {tile_px} is not a multiple of {VECTOR_EDGE_PX}")
    tex = line_binding(tex)
    live = np.ascontiguousarray(coverage.blocks(VECTOR_EDGE_PX))
    u, v = _float_coords(u), _float_coords(v)
    args = (VECTOR_EDGE_PX, filt in ("bilinear", "trilinear"), tex.width, tex.height,
            tex.format.bytes_per_texel, tile, line_bytes, tile_px)
    key = (same_content.digest(u), same_content.digest(v), same_content.digest(live), args)
    counted = line_memo.recall(key)
    if counted is None:
        counted = line_memo.keep(key, _tile_lines_kernel(u, v, live, *args))
    per_vector, vec_off, lines, line_off = counted
    tx = -(-live.shape[1] // (tile_px // VECTOR_EDGE_PX))
    return {(t // tx, t % tx): (per_vector[vec_off[t]:vec_off[t + 1]], lines[line_off[t]:line_off[t + 1]])
            for t in range(len(vec_off) - 1)}


def union_count(parts: list[np.ndarray]) -> int:
    """Distinct lines over several fetch entries' distinct-line arrays (one texture read by
    several fetches), in one pass (``np.unique`` of their union)."""
    if len(parts) == 1:
        return int(parts[0].size)
    sizes = np.array([p.size for p in parts], np.int64).reshape(len(parts), 1)
    return int(_union_kernel(np.concatenate(parts).astype(np.int64, copy=False), sizes)[0])


def union_per_tile(parts: list[dict]) -> dict:
    """(tile row, column) -> distinct lines over several fetch entries' ``lines_per_tile`` (one
    texture read by several fetches), counted for every tile in one pass."""
    keys = list(parts[0])
    arrays = [d[ji][1] for d in parts for ji in keys]
    sizes = np.array([a.size for a in arrays], np.int64).reshape(len(parts), len(keys))
    counts = _union_kernel(np.concatenate(arrays) if arrays else np.zeros(0, np.int64), sizes)
    return {ji: int(c) for ji, c in zip(keys, counts)}


@njit(cache=True)
def _union_kernel(lines, sizes):
    """Per tile: the distinct values over the parts' runs of ``lines`` (part-major, then tile
    order; ``sizes[part, tile]`` long), by a table stamped with the last tile that saw a line."""
    parts, tiles = sizes.shape
    out = np.zeros(tiles, np.int64)
    if lines.size == 0:
        return out
    lo, hi = lines.min(), lines.max()
    stamp = np.full(hi - lo + 1, -1, np.int64)
    starts = np.zeros((parts, tiles), np.int64)
    pos = 0
    for p in range(parts):
        for t in range(tiles):
            starts[p, t] = pos
            pos += sizes[p, t]
    for t in range(tiles):
        for p in range(parts):
            for i in range(starts[p, t], starts[p, t] + sizes[p, t]):
                c = lines[i] - lo
                if stamp[c] != t:
                    stamp[c] = t
                    out[t] += 1
    return out
