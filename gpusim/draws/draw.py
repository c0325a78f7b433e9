"""A draw (shader + targets + coverage) and what evaluating it gave.

``run_draw`` evaluates the shader (the pixels, and every fetch's real coordinates) and traces it
(the instruction DAG) from the same source, into a ``DrawRun``, with the ``LineCache`` the costing
fills; under ``evaluation.traced_only`` (the levels that read no pixel) it traces only
(``traced_run``). What a run costs is ``gpusim.cost`` (``costing.cost_draw``: one module per GPU, a table of
what each fidelity level asks of each unit), which reads this module; the cost itself is the
record ``gpusim.records.draw_cost.DrawCost``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, NamedTuple

import numpy as np

from gpusim.errors import GpusimError
from gpusim.draws import capabilities, draw_checks, evaluation, hiz_state, render_state, viewport_targets
from gpusim.draws import interpolants as interpolation
from gpusim.shader import ir, mips
from gpusim.shader.formats import Format
from gpusim.shader.compiler import run as compiled
from gpusim.shader.lang import eval_shader, trace_shader
from gpusim.units import same_content
from gpusim.units.coverage import Coverage


BLENDS = render_state.BLENDS


@dataclass(frozen=True)
class RenderTarget:
    """A colour target. ``blend`` (``render_state.BLENDS``) makes the blend unit combine the
    shader's output with what the target already holds (``Draw.dest``), at the target's storage
    precision; ``write_mask`` names the channels written (``''``: none, a depth-only draw when
    every target is masked off). An unknown blend or mask is refused: the evaluation would write
    it as no blend while the costing charged a blend's read."""

    name: str
    format: Format
    width: int
    height: int
    blend: str = "none"
    write_mask: str = "rgba"

    def __post_init__(self):
        render_state.check_blend(self.name, self.blend)
        render_state.check_write_mask(self.name, self.write_mask)

    @property
    def written(self) -> bool:
        """The draw writes at least one of the target's channels."""
        return bool(render_state.channel_mask(self.write_mask, self.format.channels).any())


@dataclass
class Draw:
    """A full-screen (or masked) draw of ``shader`` into ``targets`` under ``state``.

    ``name``: the draw's name in costs, listings and errors. ``shader``: ``def shader(sh,
    **params)``, run on arrays for the pixels and traced for the instructions; ``params`` its
    keyword arguments (constants). ``textures``: name -> ``TextureBinding`` (format and size
    the costing reads); ``texels``: name -> the stored texel values, float32 (H, W, C) of
    the binding's size and format's channels, one entry per binding (``draw_checks``).
    ``targets``: the ``RenderTarget``s (at most ``render_state.MAX_TARGETS``), target ``i``
    written by ``sh.export(i, ...)``. ``coverage``: the pixels covered. ``dest``: target index
    -> what it held before (a blend, a partial write mask, and the pixels not written read it).
    ``viewport``: (x0, y0, screen w, screen h) of a ``coverage``-sized rectangle of a larger
    screen, its uv the screen's (None: the whole screen).

    A draw that tests or writes depth or stencil carries the frame's ``depth_stencil`` buffer
    and its depth: ``quad_depth`` (a constant, the quad's), ``fragment_depth`` (a geometry
    draw's per-pixel depth, (H, W) float32 z_ndc at D24 precision, read on covered pixels only),
    or the shader's oDepth export (``render_state.ODEPTH``), which replaces either; ``hiz`` the
    buffer's coarse (Hi-Z / Hi-stencil) state, tested before shading. ``depth_name`` names the
    buffer in the frame graph: a pass whose draw writes depth or stencil writes that resource
    (``gpusim.graph.writes``).

    A geometry draw (``gpusim.draws.geometry_draw``) also states the ``triangles`` it sends to
    setup, which charge the ``setup`` unit (``setup_tri_per_clk``), and the ``vertices`` its
    vertex stage fetches and shades (``vertex_per_clk``, Xenos; None: three a triangle, a list)
    and, for an indexed draw, its ``indices`` (``index_per_clk``); 0 triangles is a full-screen quad,
    charged neither unless it meets a coarse test. With ``hiz`` the coarse unit tests the
    tiles touched (``hiz_tiles_per_clk``), a quad's two triangles set up first
    (``gpusim.units.setup``). When several fragments land on one pixel (a scene's depth-only
    draw), ``fragments_px`` is the fragments the ROP tests (None: one per covered pixel).
    ``constant_groups``: the constant groups written before the draw (the command processor's
    ``constant_group_clk`` each, Xenos).

    Interpolants (``sh.interp(name, comps)``, ``gpusim.draws.interpolants``): ``uv`` is the
    screen position by default; ``interpolants`` gives any number of named ones by their values
    at the quad's four corners, {name: (4, comps)} in the order top-left, top-right,
    bottom-left, bottom-right of the draw's rectangle, interpolated at each pixel centre (the
    corners must be affine, as a rectangle's two triangles interpolate them);
    ``fragment_interpolants`` {name: (H, W, comps) float32} gives each pixel's value, as a
    geometry draw computes it from per-vertex attributes (perspective-correct). A name in both
    is refused; one named ``uv`` replaces the default."""

    name: str
    shader: Callable
    params: dict
    textures: dict[str, ir.TextureBinding]
    texels: dict[str, np.ndarray | list[np.ndarray]]  # stored texel values as float32 (H, W, C),
    # by texture name; a texture bound with mip levels: level 0 (gpusim makes the rest) or every level
    targets: list[RenderTarget]
    coverage: Coverage
    dest: dict[int, np.ndarray] = field(default_factory=dict)  # what blended targets held before
    viewport: tuple[int, int, int, int] | None = None  # (x0, y0, screen w, screen h) of a sub-rectangle
    state: render_state.RenderState = render_state.RenderState()
    depth_stencil: render_state.DepthStencil | None = None
    quad_depth: float | None = None
    hiz: hiz_state.Coarse | None = None  # the buffer's Hi-Z / Hi-stencil, tested before shading
    fragment_depth: np.ndarray | None = None  # (H, W) float32 z_ndc per pixel (geometry draws)
    triangles: int = 0  # triangles sent to setup (geometry draws)
    fragments_px: int | None = None  # fragments the ROP tests, several per pixel (None: one each)
    interpolants: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (4 corners, comps)
    fragment_interpolants: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (H, W, comps)
    depth_name: str = "depth"  # the frame graph's name of ``depth_stencil`` (a pass writing it writes that)
    vertices: int | None = None  # vertices the vertex stage fetches and shades (None: 3 a triangle)
    indices: int | None = None  # an indexed draw's indices (None: not indexed)
    constant_groups: int = 0  # constant groups written before the draw

    def __post_init__(self):
        if len(self.targets) > render_state.MAX_TARGETS:
            raise GpusimError(f"draw {self.name}: {len(self.targets)} render targets, at most "
                              f"{render_state.MAX_TARGETS}")
        fd = self.fragment_depth
        if fd is not None and (fd.shape != (self.coverage.height, self.coverage.width)
                               or fd.dtype != np.float32):
            raise GpusimError(f"draw {self.name}: fragment depth {fd.shape} {fd.dtype} is not "
                              f"float32 ({self.coverage.height}, {self.coverage.width})")
        for b in self.textures.values():
            mips.check_levels(b)
        self.texels = draw_checks.checked_texels(self.name, self.textures, self.texels)
        if not (isinstance(self.triangles, int) and self.triangles >= 0):
            raise GpusimError(f"draw {self.name}: triangles {self.triangles!r} is not a count")
        for key in ("vertices", "indices", "constant_groups"):
            n = getattr(self, key)
            if n is not None and not (isinstance(n, int) and not isinstance(n, bool) and n >= 0):
                raise GpusimError(f"draw {self.name}: {key} {n!r} is not a count")
        interpolation.check_corners(self.name, self.interpolants)
        both = set(self.interpolants) & set(self.fragment_interpolants)
        if both:
            raise GpusimError(f"draw {self.name}: interpolant {sorted(both)[0]!r} given both by "
                              f"its corners and per fragment")

    def sub_rectangle(self, x0: int, y0: int, w: int, h: int, targets: list[RenderTarget]) -> "Draw":
        """The ``w`` x ``h`` rectangle at (``x0``, ``y0``) of this whole-screen draw as a draw of
        its own into ``targets`` (its coverage that rectangle's, its viewport on this screen): a
        tiled renderer's draw of one tile. A copy of this checked draw, not checked again (its
        texels, counts and interpolants are this draw's: thousands of tile draws would check them
        again); a draw with a per-fragment depth is built through the checks (``replace``)."""
        cov = self.coverage
        mask = None if cov.mask is None else cov.mask[y0:y0 + h, x0:x0 + w]
        changes = {"coverage": Coverage(w, h, mask), "viewport": (x0, y0, cov.width, cov.height),
                   "targets": targets}
        if self.fragment_depth is not None:
            return replace(self, **changes)
        out = object.__new__(Draw)
        out.__dict__.update(self.__dict__, **changes)
        return out

    def coverage_mask(self) -> np.ndarray:
        """The (H, W) bool mask of the pixels the draw covers (its whole rectangle without a
        mask), a copy."""
        cov = self.coverage
        return np.ones((cov.height, cov.width), bool) if cov.mask is None else cov.mask.copy()


class LineKey(NamedTuple):
    """Which cache lines: those of coordinate entry ``entry`` of a run (one executed fetch, in
    the order ``DrawRun.fetch_coords`` holds them) on a layout of ``line_bytes`` lines in square
    tiles of ``tile_texels``. (A named tuple: hashed once per fetch per draw, it must be cheap.)"""

    entry: int
    line_bytes: int
    tile_texels: int
    granule_px: int = 0  # a branch side's fetch restricted to the granules running it (0: all)


@dataclass
class LineCache:
    """What the costing derives once from a run's coordinates, indices and coverage, for every
    level and machine that asks the same: the one cache of a ``DrawRun``.

    Each kind of thing has its own store, each keyed by what it depends on: a fetch entry's
    lines (``LineKey``); a full-screen run's tile lines and tile draws (by ``tile_px``); each
    texture's distinct lines; the waterfall of a scheduled program (by its program key); the
    8x8 block of every RSX quad (coverage only); the distinct a0-relative registers per vector
    of each a0 read and loop run (indices and coverage only), and a full-screen run's per tile
    draw. A run restricted to other pixels
    (``pipeline.restrict``) starts with an empty cache; ``pipeline.split_tiles`` gives each tile
    run its lines from one pass over the parent.
    """

    fetch: dict[LineKey, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    tile_fetch: dict[tuple[int, LineKey], dict] = field(default_factory=dict)
    tiles: dict[int, list] = field(default_factory=dict)
    distinct: dict[tuple[str, int, int, int], int] = field(default_factory=dict)
    tile_distinct: dict[tuple[int, str, int, int, int], dict] = field(default_factory=dict)
    waterfall: dict[tuple, dict] = field(default_factory=dict)
    a0: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)
    tile_a0: dict[int, dict] = field(default_factory=dict)
    quad_blocks: np.ndarray | None = None
    branch: dict[tuple[int, int, int], tuple] = field(default_factory=dict)

    @staticmethod
    def _get(store: dict, key, compute: Callable):
        try:
            return store[key]
        except KeyError:
            store[key] = value = compute()
            return value

    def fetch_lines(self, key: LineKey, compute: Callable) -> tuple[np.ndarray, np.ndarray]:
        """(distinct lines per shaded vector, distinct lines over the draw) of one fetch entry."""
        return self._get(self.fetch, key, compute)

    def give_fetch_lines(self, key: LineKey, lines: tuple[np.ndarray, np.ndarray]) -> None:
        """Lines counted elsewhere (a tile run's, from one pass over its parent): kept unless
        this run already holds its own."""
        self.fetch.setdefault(key, lines)

    def tile_fetch_lines(self, tile_px: int, key: LineKey, compute: Callable) -> dict:
        """(tile row, column) -> ``fetch_lines`` of that tile draw, for one fetch entry."""
        return self._get(self.tile_fetch, (tile_px, key), compute)

    def tile_runs(self, tile_px: int, compute: Callable) -> list:
        """The ``tile_px`` tile draws of a full-screen run: [((row, column), EvaluatedPass)]."""
        return self._get(self.tiles, tile_px, compute)

    def distinct_lines(self, texture: str, line_bytes: int, tile_texels: int, parts: int,
                       compute: Callable) -> int:
        """Distinct lines of ``texture`` over the ``parts`` fetch entries that read it."""
        return self._get(self.distinct, (texture, line_bytes, tile_texels, parts), compute)

    def give_distinct_lines(self, texture: str, line_bytes: int, tile_texels: int, parts: int,
                            n: int) -> None:
        """``distinct_lines`` counted elsewhere (a tile run's, from one pass over its parent)."""
        self.distinct.setdefault((texture, line_bytes, tile_texels, parts), n)

    def tile_distinct_lines(self, tile_px: int, texture: str, line_bytes: int, tile_texels: int,
                            parts: int, compute: Callable) -> dict:
        """(tile row, column) -> ``distinct_lines`` of that tile draw, for one texture."""
        return self._get(self.tile_distinct, (tile_px, texture, line_bytes, tile_texels, parts), compute)

    def waterfall_extra(self, program_key: tuple, compute: Callable) -> dict:
        """(clause, loop run) -> extra issues per vector of a scheduled Xenos program."""
        return self._get(self.waterfall, program_key, compute)

    def a0_distinct(self, read: int, run: int, compute: Callable) -> np.ndarray:
        """Distinct registers per shaded vector that a0 read ``read`` addresses in loop run ``run``."""
        return self._get(self.a0, (read, run), compute)

    def give_a0_distinct(self, counts: dict[tuple[int, int], np.ndarray]) -> None:
        """``a0_distinct`` counted elsewhere (a tile run's, from its parent's block grid)."""
        for key, value in counts.items():
            self.a0.setdefault(key, value)

    def tile_a0_distinct(self, tile_px: int, compute: Callable) -> dict:
        """(tile row, column) -> {(read, run): ``a0_distinct`` of that tile draw}."""
        return self._get(self.tile_a0, tile_px, compute)

    def branch_grids(self, key: tuple[int, int, int], compute: Callable) -> tuple:
        """(branch, run, granule edge) -> per-granule (then, otherwise) flags of that run."""
        return self._get(self.branch, key, compute)

    def quads(self, compute: Callable) -> np.ndarray:
        """The 8x8 block of every shaded quad (``gpusim.cost.rsx``)."""
        if self.quad_blocks is None:
            self.quad_blocks = compute()
        return self.quad_blocks

    def clear(self) -> None:
        """Forget everything (a benchmark timing the address work afresh)."""
        for store in (self.fetch, self.tile_fetch, self.tiles, self.distinct, self.tile_distinct,
                      self.waterfall, self.a0, self.tile_a0, self.branch):
            store.clear()
        self.quad_blocks = None


@dataclass
class DrawRun:
    """What evaluating and tracing a draw gave: stored outputs, fetch coordinates, the DAG.

    ``fetch_coords`` holds one (u, v) entry per executed fetch, in execution order (a fetch in
    a loop once per trip); ``fetch_entry_ops`` the trace op id of each entry, so that a fetch op
    is costed from the coordinates of all its trips (``entries``). ``alu_fp16`` and ``early_z``
    are the capabilities it was evaluated with, None where they cannot matter
    (``gpusim.draws.capabilities``): the costing refuses it on a machine with others."""

    draw: Draw
    trace: ir.Trace
    outputs: dict[int, np.ndarray]  # per target: values after quantisation to its format
    fetch_coords: list[tuple[np.ndarray, np.ndarray]]
    programs: dict = field(default_factory=dict)
    a0_indices: dict[int, list[np.ndarray]] = field(default_factory=dict)
    lines: LineCache = field(default_factory=LineCache)
    fetch_entry_ops: tuple[int, ...] | None = None  # None: from the trace (``executed_fetches``)
    branch_masks: dict[int, list[np.ndarray]] = field(default_factory=dict)  # per branch run: takes ``then``
    depth_stencil: render_state.DepthStencil | None = None  # the buffer after the draw's tests
    tested_px: int | None = None  # pixels whose depth/stencil the ROP tested (None: the coverage's)
    rop_mask: np.ndarray | None = None  # (H, W): pixels a late-tested draw writes (None: its coverage)
    hiz: hiz_state.Coarse | None = None  # the coarse state after the draw (a draw given one)
    hiz_tiles_rejected: int = 0  # tiles its coarse test rejected, of the
    hiz_tiles_touched: int = 0  # tiles it covers
    alu_fp16: bool | None = None  # evaluated with fp16 ALUs (None: no half op, it cannot matter)
    early_z: bool | None = None  # evaluated with the per-pixel test early (None: it cannot matter)
    fetch_coarse: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    # entry -> the (u, v) of the coarser level a trilinear fetch of a mip-mapped texture also reads
    exports_depth: bool = False  # the shader exported the pixels' depth (oDepth)
    evaluated: bool = True  # the shader was run on the pixels (False: traced only, ``evaluation``)
    _entries: dict[int, tuple[int, ...]] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.fetch_entry_ops is None:
            self.fetch_entry_ops = tuple(self.trace.executed_fetches())
        self._entries = {}
        for i, op_id in enumerate(self.fetch_entry_ops):
            self._entries[op_id] = self._entries.get(op_id, ()) + (i,)

    def entries(self, op_id: int) -> tuple[int, ...]:
        """The indices into ``fetch_coords`` of every executed trip of fetch op ``op_id``."""
        return self._entries.get(op_id, ())


def executed_fetches(name: str, trace: ir.Trace, evaluated: int) -> tuple[int, ...]:
    """The trace's executed fetch ops, checked against the ``evaluated`` fetches the shader ran
    (a count that differs means the trace is of another shader): every evaluation path's check."""
    executed = tuple(trace.executed_fetches())
    if len(executed) != evaluated:
        raise GpusimError(f"draw {name}: its shader ran {evaluated} fetches where "
                          f"its trace runs {len(executed)} (the trace is of another shader?)")
    return executed


def run_draw(draw: Draw, trace: ir.Trace | None = None, programs: dict | None = None,
             alu_fp16: bool | None = None, *, early_z: bool | None = None,
             machine=None) -> DrawRun:
    """Evaluate and trace ``draw`` for ``machine`` (a ``gpusim.machines.Machine``: its fp16
    ALUs and where its per-pixel test runs), or with those two stated, or for no machine where
    neither can matter (``gpusim.draws.capabilities``: a shader with no ``half`` op, a draw with
    no per-pixel test that could run early); a draw where one matters and is neither given is
    refused, and the run records what it was evaluated with (``DrawRun.alu_fp16``, ``early_z``),
    so that the costing refuses it on a machine that differs. Draws of one shader whose
    constants alone differ (a tile's lights) may pass the ``trace`` of the first and share its
    scheduled ``programs``.
    ``alu_fp16`` (``Machine.has_fp16_alu``): the shader's ``half`` values rounded to float16;
    the trace does not depend on it.

    Under a render state that tests (alpha, stencil, depth) the pixels that pass are written.
    ``early_z`` (``Machine.early_z_per_pixel``): the per-pixel test can run before the shader,
    so a draw whose tests allow it (no alpha test, no oDepth) shades only the pixels that pass
    (the run's draw has them as coverage); without it, or for any other draw, the draw shades
    what it covers (less the tiles the coarse test rejects) and writes the pixels that pass
    (``DrawRun.rop_mask``). What is written, and the buffer after, do not depend on it.

    Under ``evaluation.traced_only`` the shader is not evaluated (``traced_run``)."""
    viewport_targets.check_sizes(draw)
    prog = compiled.program(draw.name, draw.shader, draw.textures, **draw.params)
    if trace is None:
        trace = prog.trace if prog is not None else trace_shader(draw.name, draw.shader, draw.textures,
                                                                  **draw.params)
    alu_fp16, fp16_held = capabilities.alu_fp16_for(draw.name, trace, alu_fp16, machine)
    if not evaluation.pixels():
        return traced_run(draw, trace, programs, fp16_held, early_z, machine)
    interps = interpolation.per_pixel(draw)
    sh = None if prog is None else compiled.evaluate(
        prog, draw.textures, draw.texels, draw.coverage.width, draw.coverage.height, draw.viewport,
        alu_fp16=alu_fp16, interps=interps)
    if sh is None:
        sh = eval_shader(draw.name, draw.shader, draw.textures, draw.texels,
                         draw.coverage.width, draw.coverage.height, draw.viewport,
                         alu_fp16=alu_fp16, interps=interps, **draw.params)
    executed = executed_fetches(draw.name, trace, len(sh.fetch_coords))
    tests = _tests(draw, sh.outputs)
    early_z, early_held = capabilities.early_z_for(draw.name, draw.state, sh.outputs, early_z, machine)
    written = None if tests is None else tests[0]
    outs = {}
    for i, rt in enumerate(draw.targets):
        if i in sh.outputs:
            output = draw_checks.exported(draw.name, rt.name, rt.format, sh.outputs[i])
            write = screen_target_write if viewport_targets.screen_sized(draw, rt) else target_write
            stored = write(draw, i, rt, output, written)
            if stored is not None:
                outs[i] = stored
    flat = same_content.shared([a for uv in sh.fetch_coords for a in uv])
    coords = list(zip(flat[0::2], flat[1::2]))
    run = DrawRun(draw, trace, outs, coords, programs={} if programs is None else programs,
                  exports_depth=render_state.ODEPTH in sh.outputs,
                  a0_indices=sh.a0_indices, fetch_entry_ops=executed, branch_masks=sh.branch_masks,
                  alu_fp16=fp16_held, early_z=early_held,
                  fetch_coarse=sh.fetch_coarse)
    _apply_tests(run, draw, tests, render_state.ODEPTH in sh.outputs, early_z)
    evaluation.heard(run)
    return run


def _apply_tests(run: DrawRun, draw: Draw, tests, odepth: bool, early_z: bool) -> None:
    """Record on ``run`` what the draw's tests (``_tests``) gave: the buffer and coarse state
    after, the pixels tested, and the pixels shaded (early Z) or written (late)."""
    if tests is not None:
        written = tests[0]
        run.depth_stencil = tests[1]
        run.tested_px = draw.coverage.pixels if draw.fragments_px is None else draw.fragments_px
        shaded = draw
        if tests[2] is not None:  # the coarse test: rejected tiles are neither shaded nor tested
            coarse, run.hiz = tests[2]
            run.hiz_tiles_rejected, run.hiz_tiles_touched = coarse.tiles_rejected, coarse.tiles_touched
            run.tested_px = int(coarse.kept.sum())
            shaded = replace(draw, coverage=Coverage(draw.coverage.width, draw.coverage.height, coarse.kept))
        if draw.state.alpha_test.active or odepth or not early_z:
            run.rop_mask = written
            run.draw = shaded
        else:
            run.draw = replace(draw, coverage=Coverage(draw.coverage.width, draw.coverage.height, written))
    elif draw.hiz is not None:
        run.hiz = draw.hiz


def traced_run(draw: Draw, trace: ir.Trace, programs: dict | None, alu_fp16: bool | None,
               early_z: bool | None, machine) -> DrawRun:
    """``run_draw`` without evaluating the shader (``evaluation.traced_only``): what a level
    that counts the trace and the coverage reads, and no shaded pixel. The fixed-function tests
    run as evaluated where geometry decides them (the quad's or the fragments' depth against
    the buffer held, the stencil, the coarse test of that depth); assumed in place of what the
    shader would say: every covered pixel passes the alpha test, and a draw exporting its depth
    (oDepth) passes every test, leaves the buffer and the coarse state as they were and has no
    tile rejected (the tiles it covers are tested). No fetch coordinate, branch mask or a0
    index is recorded (the costing takes both sides of a branch and each texture's footprint);
    each target written holds what the draw says it held (``dest``), else zeros. The
    capabilities are recorded as an evaluation would record them."""
    exported = {o.target: None for o in trace.exports()}
    early, early_held = capabilities.early_z_for(draw.name, draw.state, exported, early_z, machine)
    outs = {}
    for i, rt in enumerate(draw.targets):
        if i not in exported:
            continue
        held = draw.dest.get(i)
        if held is None and not rt.written:
            continue
        outs[i] = held if held is not None else np.zeros((rt.height, rt.width, rt.format.channels),
                                                         np.float32)
    odepth = render_state.ODEPTH in exported
    run = DrawRun(draw, trace, outs, [], programs={} if programs is None else programs,
                  exports_depth=odepth, fetch_entry_ops=(), alu_fp16=alu_fp16, early_z=early_held,
                  evaluated=False)
    _apply_tests(run, draw, _traced_tests(draw, odepth), odepth, early)
    return run


def _traced_tests(draw: Draw, odepth: bool):
    """``_tests`` of a draw whose shader is not evaluated (``traced_run``): the alpha test
    passes every pixel; with an oDepth export every covered pixel passes, nothing changes."""
    st = draw.state
    if not (st.alpha_test.active or st.uses_depth_stencil):
        return None
    if not st.uses_depth_stencil:
        return draw.coverage_mask(), None, None
    if not odepth:
        return _tests(draw, {}, alpha=False)
    covered = draw.coverage_mask()
    coarse = None
    if draw.hiz is not None:
        coarse = (hiz_state.CoarseTest(covered, 0, hiz_state.tiles_touched(draw.hiz, covered)), draw.hiz)
    return covered, draw.depth_stencil, coarse


def target_write(draw: Draw, i: int, rt: RenderTarget, output: np.ndarray,
                 written: np.ndarray | None) -> np.ndarray | None:
    """What target ``i`` holds after the draw: the shader's ``output`` blended with what it held
    (``draw.dest``), on the channels of its write mask, on the pixels written (``written``, else
    the coverage), at its storage precision. None when the draw writes none of its channels and
    nothing held is given. Without ``dest`` the pixels not written hold the shader's value."""
    full = np.broadcast_to(output, (rt.height, rt.width, output.shape[-1]))
    data = full[..., : rt.format.channels]
    dest = draw.dest.get(i)
    if rt.blend != "none":
        if dest is not None:
            alpha = full[..., 3] if full.shape[-1] > 3 else np.ones(full.shape[:2], np.float32)
            data = render_state.blend(rt.blend, data, dest, alpha)
        elif rt.blend != "multiply":
            raise GpusimError(f"draw {draw.name}: target {rt.name} blends {rt.blend!r} but the "
                              f"draw is not given what it holds (dest)")
    keep = render_state.channel_mask(rt.write_mask, rt.format.channels)
    if not keep.all():
        if dest is None:
            if not keep.any():
                return None
            raise GpusimError(f"draw {draw.name}: target {rt.name} writes channels "
                              f"{rt.write_mask!r} only but the draw is not given what it holds (dest)")
        data = np.where(keep, data, dest)
    mask = draw.coverage.mask if written is None else written
    if mask is not None and dest is not None:
        data = np.where(mask[..., None], data, dest)
    return rt.format.round_trip(data)


def screen_target_write(draw: Draw, i: int, rt: RenderTarget, output: np.ndarray,
                        written: np.ndarray | None) -> np.ndarray | None:
    """``target_write`` of a draw over its viewport's rectangle into target ``i`` of the
    screen's size (``viewport_targets``): the rectangle as ``target_write`` writes a target of
    its size, every other pixel what ``draw.dest`` held (else 0, a cleared target)."""
    box = viewport_targets.rectangle(draw)
    dest = draw.dest.get(i)
    part = replace(draw, dest={**draw.dest, i: dest[box]} if dest is not None else draw.dest)
    inside = target_write(part, i, replace(rt, width=draw.coverage.width, height=draw.coverage.height),
                          output, written)
    if inside is None:
        return None
    return viewport_targets.paste(draw, rt, dest, inside)


def _tests(draw: Draw, outputs: dict[int, np.ndarray], alpha: bool = True):
    """(pixels that pass, the depth-stencil buffer after, (the coarse test, the coarse state
    after) or None) of the draw's coarse, alpha, stencil and depth tests; None when its state
    tests nothing. ``alpha`` False: the alpha test passes every pixel (a traced-only run)."""
    st = draw.state
    if not (st.alpha_test.active or st.uses_depth_stencil):
        return None
    cov = draw.coverage
    shape = (cov.height, cov.width)
    live = np.ones(shape, bool) if cov.mask is None else cov.mask.copy()
    covered = live.copy()
    if st.alpha_test.active and alpha:
        if 0 not in outputs or outputs[0].shape[-1] < 4:
            raise GpusimError(f"draw {draw.name}: alpha test {st.alpha_test.func} but the shader "
                              f"exports no alpha to target 0")
        alpha = np.broadcast_to(outputs[0][..., 3], shape)
        live &= render_state.compare(st.alpha_test.func, alpha, np.float32(st.alpha_test.ref))
    if not st.uses_depth_stencil:
        return live, None, None
    held = draw.depth_stencil
    if held is None:
        raise GpusimError(f"draw {draw.name}: its render state tests depth or stencil but it "
                          f"is given no depth-stencil buffer")
    if held.shape != shape:
        raise GpusimError(f"draw {draw.name}: depth-stencil buffer {held.shape[1]}x{held.shape[0]} "
                          f"against a {cov.width}x{cov.height} draw")
    if render_state.ODEPTH in outputs:
        incoming = render_state.d24(np.broadcast_to(outputs[render_state.ODEPTH][..., 0], shape))
    elif draw.fragment_depth is not None:
        incoming = render_state.d24(draw.fragment_depth)
    elif draw.quad_depth is not None:
        incoming = np.full(shape, render_state.d24(np.float32(draw.quad_depth)), np.float32)
    else:
        incoming = None
    try:
        coarse = None
        if draw.hiz is not None:
            known = None if render_state.ODEPTH in outputs else incoming
            coarse = hiz_state.coarse_test(draw.hiz, st, known, covered)
            live &= coarse.kept
        passed, after = render_state.depth_stencil_test(st, held, incoming, live)
        if coarse is None:
            return passed, after, None
        return passed, after, (coarse, hiz_state.update(draw.hiz, st, held, after, passed))
    except GpusimError as e:
        raise GpusimError(f"draw {draw.name}: {e}") from None
