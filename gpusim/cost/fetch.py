"""Texture fetches as both GPUs cost them: clocks at the format's rate, or per shaded vector from
the cache lines of the real coordinates, and the compulsory traffic to memory.

A fetch op of the scheduled program runs ``trips`` times per pixel (a loop body's fetch once per
iteration); the evaluation recorded one coordinate entry per executed fetch
(``DrawRun.fetch_coords``, ``DrawRun.entries``). With real lines each trip is costed from its own
entry's coordinates, so a fetch in a loop costs what the same fetches unrolled would, and a
fetch after the loop is costed from its own coordinates.

A fetch on a dynamic branch's side is made only by the granules that run that side
(``gpusim.cost.branch``): a vector outside them costs it nothing, and its lines (per vector and
over the draw) are those of the pixels of the running granules.

A Xenos ``getWeights2D`` (``ir.GET_WEIGHTS``, one of the ops a depth-compare fetch lowers to
there) goes through the fetch unit as a fetch instruction at the fetch rate but reads no texel:
it costs its issue at the rate and no cache line nor byte.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpusim.cost import branch as branching
from gpusim.draws.draw import Draw, DrawRun, LineKey
from gpusim.machines import Machine
from gpusim.shader import ir
from gpusim.units import texture
from gpusim.units.coverage import VECTOR_EDGE_PX, Coverage


@dataclass(frozen=True)
class FetchCost:
    """One fetch op's texture clocks: ``per_group`` clk for a group of lanes at the format's
    rate, ``trips`` executions per pixel; with real addresses ``per_trip`` holds, for each
    executed trip, clk per shaded vector (the larger of that rate and the trip's distinct cache
    lines over ``tex_lines_per_clk``) and ``unique`` each trip's distinct lines over the draw
    (None and (): no addresses)."""

    texture: str
    per_group: float
    trips: int
    per_trip: tuple[np.ndarray, ...] | None = None
    unique: tuple[np.ndarray, ...] = ()

    @property
    def per_vector(self) -> np.ndarray | None:
        """Clk per shaded vector over all the op's trips (None: no addresses)."""
        if self.per_trip is None:
            return None
        return self.per_trip[0] if len(self.per_trip) == 1 else np.sum(self.per_trip, axis=0)

    def trip_vectors(self, vectors: int) -> tuple[np.ndarray, ...]:
        """Clk per shaded vector of each trip; without addresses one rate-only row for all."""
        if self.per_trip is None:
            return (np.full(vectors, self.per_group),)
        return self.per_trip


def line_key(entry: int, line_bytes: int, tile: int, op: ir.Op, granule_px: int = 0):
    """The line cache's key of one executed fetch: its entry's, or for a point tap of a lowered
    compare fetch (``ir.Op.tap``, which shares the compare's entry) that key and the tap's."""
    key = LineKey(entry, line_bytes, tile, granule_px)
    return key if op.tap is None else (key, op.tap)


def _sampled_at(run: DrawRun, entry: int, op: ir.Op) -> tuple[np.ndarray, np.ndarray, str]:
    """(u, v, filter) the texture unit sees for ``op`` at ``entry``: the entry's coordinates and
    the op's filter, or a tap's point fetch at its offset from them."""
    u, v = run.fetch_coords[entry]
    if op.tap is None:
        return u, v, op.filter
    return u + np.float32(op.tap[0]), v + np.float32(op.tap[1]), "point"


def _level_lines(run: DrawRun, entry: int, op: ir.Op, cov: Coverage, line_bytes: int,
                 tile: int) -> tuple[np.ndarray, np.ndarray]:
    """``texture.lines_per_vector`` of one executed fetch over ``cov``; a trilinear fetch of a
    mip-mapped texture adds its coarser level's (``DrawRun.fetch_coarse``: per vector the sum,
    the two levels' lines being apart; over the draw the union)."""
    u, v, filt = _sampled_at(run, entry, op)
    lines, distinct = texture.lines_per_vector(u, v, op.texture, filt, cov, line_bytes, tile)
    coarse = run.fetch_coarse.get(entry) if op.tap is None else None
    if coarse is None:
        return lines, distinct
    more, apart = texture.lines_per_vector(coarse[0], coarse[1], op.texture, filt, cov, line_bytes, tile)
    return lines + more, np.union1d(distinct, apart)


def entry_lines(machine: Machine, run: DrawRun, entry: int, op: ir.Op) -> tuple[np.ndarray, np.ndarray]:
    """(distinct lines per shaded vector, distinct lines over the draw) of one executed fetch,
    from its evaluated coordinates; cached on the run for every level and machine of the same
    line size and tiling."""
    line_bytes, tile = int(machine["tex_line_bytes"]), int(machine["tex_tile_texels"])

    def compute():
        return _level_lines(run, entry, op, run.draw.coverage, line_bytes, tile)

    return run.lines.fetch_lines(line_key(entry, line_bytes, tile, op), compute)


def branch_entry_lines(machine: Machine, run: DrawRun, entry: int, op: ir.Op, k: int,
                       edge: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``entry_lines`` of a fetch on a branch side in the branch's run ``k``: only the pixels of
    the granules that run the side fetch (per shaded vector, 0 lines where none does); None
    when every granule runs it (the entry's own lines)."""
    pixels = branching.fetch_pixels(run, op.branch, op.side, k, edge)
    if pixels is None:
        return None
    line_bytes, tile = int(machine["tex_line_bytes"]), int(machine["tex_tile_texels"])

    def compute():
        cov = run.draw.coverage
        full = np.zeros(cov.vectors, np.int64)
        part = Coverage(cov.width, cov.height, pixels)
        if not pixels.any():
            return full, np.zeros(0, np.int64)
        lines, distinct = _level_lines(run, entry, op, part, line_bytes, tile)
        full[branching_runs(cov, part)] = lines
        return full, distinct

    return run.lines.fetch_lines(line_key(entry, line_bytes, tile, op, edge * edge), compute)


def branching_runs(cov: Coverage, part: Coverage) -> np.ndarray:
    """Which of ``cov``'s shaded vectors are ``part``'s (a subset of its pixels), in order."""
    return part.blocks(VECTOR_EDGE_PX)[cov.blocks(VECTOR_EDGE_PX)]


def fetch_costs(machine: Machine, run: DrawRun, fetch_ops, real_lines: bool,
                lanes_per_group: int) -> list[FetchCost]:
    """Each fetch op's texture clocks; with ``real_lines`` each trip's lines per vector from the
    coordinates the evaluation recorded for it (an op with none recorded: rate only). A fetch
    on a branch side costs only the vectors whose granule runs the side (at the rate alone:
    the rate per such vector)."""
    rate = machine["tex_filtered_per_clk"]
    wide = machine["tex_wide_rate_factor"]
    tri = machine["tex_trilinear_rate_factor"]
    lines_per_clk = machine["tex_lines_per_clk"]
    edge = branching.granule_edge(machine)
    out = []
    for op, trips in fetch_ops:
        tex = op.texture
        per_group = lanes_per_group / (rate * texture.op_rate_factor(op, wide, tri))
        in_branch = op.branch is not None and op.branch in run.branch_masks
        entries = run.entries(op.id) if real_lines and op.opcode != ir.GET_WEIGHTS else ()
        if not entries:
            if in_branch:
                per_trip = tuple(per_group * branching.vector_runs(run, op.branch, op.side, k, edge)
                                 for k in range(trips))
                out.append(FetchCost(tex.name, per_group, trips, per_trip))
            else:
                out.append(FetchCost(tex.name, per_group, trips))
            continue
        per_trip, unique = [], []
        for k, e in enumerate(entries):
            got = branch_entry_lines(machine, run, e, op, k, edge) if in_branch else None
            if got is None:
                lines, distinct = entry_lines(machine, run, e, op)
                per_trip.append(np.maximum(per_group, lines / lines_per_clk))
            else:
                lines, distinct = got
                runs = branching.vector_runs(run, op.branch, op.side, k, edge)
                per_trip.append(np.where(runs, np.maximum(per_group, lines / lines_per_clk), 0.0))
            unique.append(distinct)
        out.append(FetchCost(tex.name, per_group, trips, tuple(per_trip), tuple(unique)))
    return out


def fetch_total_clk(c: FetchCost, groups: int) -> int:
    """A fetch op's texture busy clocks over the draw: each trip's lines, or the rate's."""
    if c.per_trip is not None:
        return sum(math.ceil(float(p.sum())) for p in c.per_trip)
    return math.ceil(groups * c.per_group * c.trips)


def fetch_memory_bytes(machine: Machine, run: DrawRun, costs: list[FetchCost]) -> int:
    """Compulsory bytes: each texture's distinct lines where addresses are known (the union over
    every trip of every fetch of it), else the footprint of the region its fetches sample
    (``sampled_footprint_bytes``). The cache is assumed to hold a draw's
    working set (the Xenos and RSX texture cache sizes are not public)."""
    line_bytes, tile = int(machine["tex_line_bytes"]), int(machine["tex_tile_texels"])
    lines_by_tex: dict[str, list[np.ndarray]] = {}
    for c in costs:
        lines_by_tex.setdefault(c.texture, []).extend(c.unique)
    mem_bytes = 0
    for name, parts in lines_by_tex.items():
        if parts:
            mem_bytes += _distinct_count(run, name, parts, line_bytes, tile) * line_bytes
        else:
            mem_bytes += sampled_footprint_bytes(run, name)
    return mem_bytes


def _distinct_count(run: DrawRun, name: str, parts: list[np.ndarray], line_bytes: int, tile: int) -> int:
    """Distinct lines of texture ``name`` over the distinct-line arrays of its fetch entries."""
    return run.lines.distinct_lines(name, line_bytes, tile, len(parts), lambda: texture.union_count(parts))


class LineReads:
    """What ``fetch_costs`` and ``fetch_memory_bytes`` read of a run's cache lines on one machine
    (every fetch entry's lines per vector, every texture's distinct lines), for the many runs
    that share one program and entries (the tile draws of one parent): the entries and groups
    are found once, each run's values from its own line cache (counted there if missing)."""

    def __init__(self, machine: Machine, run: DrawRun, fetch_ops):
        """The entries and texture groups of ``run`` (any run of the program) on ``machine``."""
        self.line_bytes, self.tile = int(machine["tex_line_bytes"]), int(machine["tex_tile_texels"])
        self.machine = machine
        self.entries = [(line_key(e, self.line_bytes, self.tile, op), e, op)
                        for op, _ in fetch_ops if op.opcode != ir.GET_WEIGHTS for e in run.entries(op.id)]
        groups: dict[str, list[int]] = {}
        for i, (_, _, op) in enumerate(self.entries):
            groups.setdefault(op.texture.name, []).append(i)
        self.groups = list(groups.items())

    def of(self, run: DrawRun) -> tuple[tuple[bytes, ...], tuple[tuple[str, int], ...]]:
        """(each entry's lines per vector as bytes, (texture, distinct lines) per texture)."""
        cache = run.lines.fetch
        got = []
        for key, e, op in self.entries:
            lines = cache.get(key)
            got.append(entry_lines(self.machine, run, e, op) if lines is None else lines)
        counts = tuple((name, _distinct_count(run, name, [got[i][1] for i in idx], self.line_bytes, self.tile))
                       for name, idx in self.groups)
        return tuple(g[0].tobytes() for g in got), counts


def texture_clk_and_bytes(machine: Machine, run: DrawRun, fetch_ops, real_lines: bool,
                          lanes_per_group: int, groups: int) -> tuple[int, int]:
    """(texture busy clk, texture bytes from memory) over all fetches of the draw: ``groups``
    groups of ``lanes_per_group`` lanes at the rate, or each vector's lines."""
    costs = fetch_costs(machine, run, fetch_ops, real_lines, lanes_per_group)
    clk = sum(fetch_total_clk(c, groups) for c in costs)
    return clk, fetch_memory_bytes(machine, run, costs)


def footprint_bytes(draw: Draw, tex: ir.TextureBinding) -> int:
    """Compulsory bytes of ``tex`` for a draw without real addresses: the whole texture for a
    full-screen draw, the share of the screen the draw covers for a draw over a viewport
    rectangle (a tile's quad reads its tile's texels, not the screen's)."""
    full = texture.texture_bytes(tex)
    if draw.viewport is None:
        return full
    screen = max(1, draw.viewport[2] * draw.viewport[3])
    return math.ceil(full * min(1.0, draw.coverage.pixels / screen))


def sampled_footprint_bytes(run: DrawRun, name: str) -> int:
    """Compulsory bytes of texture ``name`` for a level without cache-line addresses: the texels
    its fetches sample, from their evaluated coordinates over the draw's coverage (the
    rectangle they span with each filter's footprint, at most one texel per tap,
    ``texture.sampled_texels``), not the whole texture: a pass reading a small region of a
    large texture is charged that region, a full-screen pass at the texture's resolution the
    whole of it. A texture the shader never fetches costs nothing; one whose fetches have no
    recorded coordinates keeps ``footprint_bytes``, and in a run traced without its pixels
    (``DrawRun.evaluated`` False: ``roofline`` and ``analytic``) at most one texel a tap of the
    trace's fetches of it over the covered pixels: no coordinate says which region they read."""
    tex = run.draw.textures[name]
    cov = run.draw.coverage
    rects, taps, seen = [], 0, False
    for entry, op_id in enumerate(run.fetch_entry_ops):
        op = run.trace.op(op_id)
        if op.texture is None or op.texture.name != name:
            continue
        seen = True
        u, v = run.fetch_coords[entry]
        rect = texture.sampled_rect(u, v, op.filter, tex, cov.mask)
        if rect is not None:
            rects.append(rect)
            taps += cov.pixels * _taps(op.filter, tex)
    if not seen:
        ops = [op for op in run.trace.fetches() if op.texture is not None and op.texture.name == name]
        if not ops:
            return 0
        whole = footprint_bytes(run.draw, tex)
        if run.evaluated:
            return whole
        taps = sum(run.trace.loop_trips(op.loop) * _taps(op.filter, tex) for op in ops)
        return min(whole, cov.pixels * taps * tex.format.bytes_per_texel)
    return texture.sampled_texels(rects, taps) * tex.format.bytes_per_texel


def _taps(filt: str, tex: ir.TextureBinding) -> int:
    """Texels one fetch of ``filt`` reads at most (a trilinear fetch of a mip-mapped texture: 8)."""
    return {"point": 1, "bilinear": 4}.get(filt, 4 if tex.levels == 1 else 8)


def bound_sampled_bytes(run: DrawRun) -> int:
    """Every bound texture's ``sampled_footprint_bytes``: the raw-count level's traffic (no
    program; the fetches' recorded coordinates say what each texture gives the draw)."""
    return sum(sampled_footprint_bytes(run, name) for name in run.draw.textures)
