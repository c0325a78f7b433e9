"""The CSM part of ``reverse_hiz``: a sun's cascaded shadow mask (L8) over a deep scene, its
cascades' pixels found four ways (``method``), with or without conditional tests.

Input: the scene's depth buffer at the frame size (``gpusim.scene.raster.render``: its D24
depth and perspective camera). The G-buffer pass that wrote it is not part of this technique's
cost: the depth is an input of the frame (read as a texture by every mask pass; on Xenos its
resolve is the G-buffer's, not costed here), and the Hi-Z it left (LESS, exact at its depth) is
what ``cuboid_front`` meets.

Per cascade (``passes.reverse_hiz.cascades.fit_cascades`` with ``p``'s sun, count, split and map size):
its shadow map (``gpusim.draws.geometry_draw.shadow_map``: a depth-only draw of the scene from the
light, costed at the Z-only rate; on Xenos resolved to a D24 texture for the mask pass to
sample) and mask passes writing the L8 mask (``R8``: 32bpp in Xenos EDRAM, resolved to R8 once
at the end; in GDDR3 on RSX) with the PCF shader of ``reverse_hiz_csm_shaders``. The mask target
starts cleared to 1 (lit: the sky and pixels in no cascade; the clear is not costed).

- ``fullscreen``: one full-screen pass choosing the cascade per pixel (a branch per cascade);
  every shadow map is resident (one buffer per cascade), so ``conditional`` has no effect.
- ``cuboid_front``: per cascade, nearest first, the receiver cuboid's front faces with depth
  LESS_EQUAL against the scene's depth (Hi-Z LESS), the stencil rejecting the pixels a nearer
  cascade wrote and marking those it writes, the shader rejecting the pixels outside the cuboid
  through the alpha test (the talk's "A will waste fill rate": what lies behind the cuboid is
  shaded and discarded). A cuboid holding the eye or a corner of the near plane has its front
  faces behind the eye: it is drawn as a full-screen quad at depth 0 instead (depth and Hi-Z
  then pass everything; the shader's test does the work).
- ``cuboid_reverse`` (the talk's): the reverse reload (``gpusim.cost.hiz_reload.reload`` GREATER),
  then the cuboid's back faces (cull front) with depth GREATER_EQUAL (a pixel passes where its
  surface is in front of the back face: inside the cuboid along the ray), the stencil as above.
- ``cuboid_reverse_minmax``: as ``cuboid_reverse``, each cascade's dilated min/max map made on
  the GPU from its shadow map (``passes.reverse_hiz.minmax``) and each cuboid drawn twice (the
  talk's "Min/Max Shadow Maps"): the single-tap pass (fully lit -> 1, fully shadowed -> 0, written and marked in the
  stencil; partial pixels export alpha 0 and the alpha test GREATER 0 discards them, so their
  stencil stays), the Hi-stencil rebuilt, then the PCF pass on what remains.

Stencil: every cuboid pass tests ``0 == held`` (func EQUAL, ref 0) and INCR_SATs on pass, so
a pixel a nearer cascade wrote is rejected and the stencil after cascade k is 1 on the pixels
cascades 0..k shaded. The ops change no failing pixel, so Hi-Z keeps rejecting. Before cascade
k >= 1 the Hi-stencil (EQUAL 0) is rebuilt from the stencil cascade k - 1 left
(``gpusim.cost.hiz_reload.reload_stencil``, costed): a tile every pixel of which a nearer cascade
shaded is rejected before shading (``update`` only marks a written tile MIXED). Without it, no
per-pixel early test on either console, every pixel a later cuboid covers would be shaded again
and discarded by the ROP's stencil test; with it the overdraw is the talk's "mostly 1, a smaller
share at 2" (tiles on a cascade's border).

``conditional``: per cascade, the cuboid is first drawn depth-only with the same depth and
stencil tests and no stencil write, counting an occlusion query (``gpusim.graph.query``); the
cascade's shadow-map render and its mask pass are predicated on it, and one shadow-map buffer
is reused by every cascade (the talk: "Nice memory saving"). Order per cascade: query draw,
shadow map, mask pass. Without it: every shadow map first (one buffer each), then the mask
passes; a cascade receiving no pixel still renders its map (the frame cannot know): its cost is
in the notes (``unconditional_waste_ms``).

Not modelled: the EDRAM placement of a shadow map's depth next to the scene's depth and the mask
target on Xenos (1024^2 D24 is 4 MiB; the three exceed 10 MiB at 720p), and whether a shadow-map
render between two mask passes disturbs the scene depth's Hi-Z (one reload serves every cascade
here). MSAA is refused with one line (the scene's depth is rendered at 1x).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from functools import lru_cache

import numpy as np

from gpusim.draws import evaluation
from gpusim.cost import hiz_reload
from gpusim.draws import hiz_state
from gpusim.draws.draw import Draw, DrawRun, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.graph import query as queries
from gpusim.graph.execute import run_graph
from gpusim.records.frame import FrameResult, PassCost
from gpusim.draws.geometry import cuboid
from gpusim.draws.geometry_draw import geometry_draw, shadow_map
from gpusim.graph.frame_graph import TARGET, TEXTURE, FrameGraph
from gpusim.machines import Machine
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.draws.render_state import AlphaTest, DepthState, DepthStencil, RenderState, StencilState
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.units import hiz as tiles
from gpusim.units.coverage import Coverage
from passes.reverse_hiz import csm_shaders as shaders
from passes.reverse_hiz import minmax as reverse_hiz_minmax
from passes.reverse_hiz.cascades import Cascade, fit_cascades
from passes.reverse_hiz.cascade_volumes import eye_inside, far_capped

NAME = "reverse_hiz"
D24S8, R8 = get_format("D24S8"), get_format("R8")
CUBOID_METHODS = ("cuboid_front", "cuboid_reverse", "cuboid_reverse_minmax")
MASK = "shadow_mask"


@lru_cache(maxsize=4)
def scene_depth(scene_name: str, width: int, height: int):
    """(the scene, its G-buffer at width x height): the frame's input depth and camera."""
    from gpusim.scene.format import load_scene  # deferred: numba kernels
    from gpusim.scene.raster import render  # deferred: numba kernels

    scene = load_scene(scene_name)
    return scene, render(scene, width, height)


def _cascade_key(p) -> tuple:
    return (p.scene_name, p.width, p.height, float(p.sun_elevation_deg), float(p.sun_azimuth_deg),
            p.cascades, float(p.split_lambda), p.shadow_map_px)


@lru_cache(maxsize=8)
def _cascades(key: tuple) -> tuple[Cascade, ...]:
    name, w, h, elev, azim, count, lam, px = key
    scene, gb = scene_depth(name, w, h)
    return fit_cascades(gb.camera, scene, elevation_deg=elev, azimuth_deg=azim, count=count,
                        split_lambda=lam, map_texels=px)


def cascades(p) -> tuple[Cascade, ...]:
    """The cascades of ``p``'s sun over its scene's camera at the frame size."""
    return _cascades(_cascade_key(p))


@evaluation.cache(maxsize=8)
def _shadow_maps(key: tuple) -> tuple[tuple[np.ndarray, DrawRun], ...]:
    scene, _ = scene_depth(*key[:3])
    return tuple(shadow_map(scene, c.camera) for c in _cascades(key))


def shadow_maps(p) -> tuple[tuple[np.ndarray, DrawRun], ...]:
    """Per cascade (its D24 codes (S, S) uint32, the run of its depth-only draw)."""
    return _shadow_maps(_cascade_key(p))


def view_constants(camera) -> tuple[float, ...]:
    """The camera's inverse projection as the shaders take it (``reverse_hiz_csm_shaders``)."""
    f, n = float(camera.far), float(camera.near)
    return (f * n, f, f - n, 2.0 / camera.x_scale, -2.0 / camera.y_scale,
            -1.0 / camera.x_scale, 1.0 / camera.y_scale)


def texel_rows(camera, cascade: Cascade) -> tuple[tuple[float, ...], ...]:
    """The 3x4 map from the camera's view space (x, y, z, 1) to cascade's (u, v, light depth):
    the composition of two affine maps, read off at the view origin and its axes (float64)."""
    eye = np.asarray(camera.position, np.float64)
    b = camera.basis()
    origin = cascade.camera.to_texel(eye)
    cols = [cascade.camera.to_texel(eye + b[i]) - origin for i in range(3)]
    m = np.column_stack(cols + [origin])
    return tuple(tuple(float(x) for x in row) for row in m)


@dataclass(frozen=True)
class Evaluated:
    """What evaluating one parameter set on one machine's coarse tiles gave: per cascade its
    shadow-map pass, query pass (conditional cuboid methods) and mask pass (None when the method
    has none), the full-screen pass (``fullscreen``), the mask, the stencil after each cascade,
    the overdraw and the Hi-Z rejected tiles per mask pass."""

    cascades: tuple[Cascade, ...]
    shadow: tuple[EvaluatedPass, ...]
    queries: tuple[EvaluatedPass | None, ...]
    masks: tuple[EvaluatedPass | None, ...]
    fullscreen: EvaluatedPass | None
    mask: np.ndarray
    stencils: tuple[np.ndarray, ...]
    overdraw: np.ndarray
    rejected_tiles: dict[str, int]
    rejected_image: np.ndarray
    tile: tuple[int, int]
    held_before: tuple[DepthStencil, ...] = ()  # the buffer each cascade's passes meet
    simple: tuple[EvaluatedPass | None, ...] = ()  # min/max: each cascade's single-tap pass
    simple_held: tuple[DepthStencil | None, ...] = ()  # min/max: the buffer its PCF pass meets
    minmax: tuple = ()  # min/max: each cascade's passes.reverse_hiz.minmax.MinMaxGpu


def _textures(w, h, s):
    return {"depth": TextureBinding("depth", D24S8, w, h), "shadow_map": TextureBinding("shadow_map", D24S8, s, s)}


def _stencil(write: bool) -> StencilState:
    """Pass where no nearer cascade wrote (0); mark what is written (1)."""
    return StencilState(enabled=True, func="EQUAL", ref=0, pass_op="INCR_SAT" if write else "KEEP")


def _rejected(draw: Draw, run: DrawRun, tile) -> np.ndarray:
    """(tiles_y, tiles_x) bool: the tiles the draw covers that its coarse test rejected."""
    cov = draw.coverage
    if run.hiz_tiles_rejected == 0:
        return np.zeros(tiles.tile_grid(cov.height, cov.width, *tile), bool)
    covered = np.ones((cov.height, cov.width), bool) if cov.mask is None else cov.mask
    shaded = run.draw.coverage.mask  # the kept pixels (no per-pixel early Z) or those written
    return tiles.tile_any(covered, *tile) & ~tiles.tile_any(shaded, *tile)


@evaluation.cache(maxsize=16)
def evaluate(p, tile: tuple[int, int], early_z: bool, alu_fp16: bool) -> Evaluated:
    """Evaluate ``p`` on a machine with coarse tiles ``tile``, per-pixel early Z ``early_z``
    and fp16 ALUs ``alu_fp16`` (the evaluation depends on nothing else of the machine)."""
    if p.msaa != 1:
        raise GpusimError(f"reverse_hiz csm: MSAA {p.msaa}x is refused (the scene's depth is rendered "
                          f"at 1x; per-sample mask passes are not modelled)")
    _, gb = scene_depth(p.scene_name, p.width, p.height)
    cam, w, h = gb.camera, p.width, p.height
    cs = cascades(p)
    maps = shadow_maps(p)
    s = p.shadow_map_px
    view = view_constants(cam)
    depth_tex = D24S8.dequantize(gb.depth_d24)
    held = DepthStencil(depth_tex, np.zeros((h, w), np.uint8))
    shadow = tuple(EvaluatedPass(f"shadow_map_{c.index}", run) for c, (_, run) in zip(cs, maps))
    map_texels = [D24S8.dequantize(codes)[..., None] for codes, _ in maps]
    mask = np.ones((h, w, 1), np.float32)
    biases = [c.depth_bias(p.bias_texels) for c in cs]
    if p.method == "fullscreen":
        return _evaluate_fullscreen(p, cam, cs, shadow, map_texels, depth_tex, biases, tile,
                                    early_z, alu_fp16)
    reverse = p.method in ("cuboid_reverse", "cuboid_reverse_minmax")
    minmax = p.method == "cuboid_reverse_minmax"
    coarse = hiz_state.Coarse(z=hiz_state.HiZ.from_depth(depth_tex, tile, "GREATER" if reverse else "LESS"),
                              stencil=hiz_state.HiStencil.from_stencil(held.stencil, tile, "EQUAL", 0))
    ds = held
    queries, masks, stencils, before = [], [], [], []
    simple, simple_held, mm_gpu = [], [], []
    overdraw = np.zeros((h, w), np.int32)
    rejected_tiles: dict[str, int] = {}
    rejected_image = np.zeros(tiles.tile_grid(h, w, *tile), np.int32)
    for c in cs:
        k = c.index
        params = {"view": view, "rows": (texel_rows(cam, c),), "cascade": k, "bias": biases[k],
                  "taps": p.pcf_taps, "reject_outside": not reverse}
        textures = _textures(w, h, s)
        texels = {"depth": depth_tex[..., None], "shadow_map": map_texels[k]}
        quad = not reverse and eye_inside(cam, c)
        poly = (far_capped(c.receiver_box, cam, f"cuboid{k}") if reverse
                else cuboid(c.receiver_box, name=f"cuboid{k}"))
        if k:  # the Hi-stencil rebuilt from what the nearer cascades wrote
            coarse = hiz_state.Coarse(coarse.z, hiz_state.HiStencil.from_stencil(ds.stencil, tile, "EQUAL", 0))
        before.append(ds)

        def draw_of(name, shader, stencil_write, prm, targets, state_extra, tex=textures, texl=texels):
            state = RenderState(depth=DepthState("GREATER_EQUAL" if reverse else "LESS_EQUAL"),
                                stencil=_stencil(stencil_write),
                                cull="front" if reverse else "back", **state_extra)
            if quad:
                return Draw(name, shader, prm, tex, texl, targets, Coverage(w, h),
                            state=replace(state, cull="none"), depth_stencil=ds, quad_depth=0.0,
                            hiz=coarse, dest={0: mask} if targets else {})
            return geometry_draw(name, shader, poly, cam, state,
                                 params=prm, textures=tex, texels=texl, targets=targets,
                                 dest={0: mask} if targets else None, depth_stencil=ds, hiz=coarse)

        if p.conditional:
            qd = draw_of(f"cuboid_query_{k}", shaders.null_pixel_shader, False, {}, [], {})
            qrun = run_draw(qd, alu_fp16=alu_fp16, early_z=early_z)
            queries.append(EvaluatedPass(qd.name, qrun))
        else:
            queries.append(None)
        extra = {} if reverse else {"alpha_test": AlphaTest("GREATER_EQUAL", 0.5)}
        steps = []
        if minmax:  # the single-tap pass first: what it classifies it writes and marks
            mm = _minmax_gpu(_cascade_key(p), k, p.minmax_block_texels, "shadow_map" if p.conditional else f"shadow_map_{k}")
            mm_gpu.append(mm)
            mtex, mtexl = mm.bindings("minmax")
            steps.append(("simple", draw_of(
                f"mask_single_tap_{k}", shaders.cascade_single_tap, True,
                {"view": view, "rows": params["rows"], "cascade": k, "bias": biases[k], "minmax": "minmax"},
                [RenderTarget(MASK, R8, w, h)], {"alpha_test": AlphaTest("GREATER", 0.0)},
                tex={**textures, **mtex}, texl={**texels, **mtexl})))
        else:
            mm_gpu.append(None)
            simple.append(None)
            simple_held.append(None)
        steps.append(("pcf", None))
        for kind, md in steps:
            if kind == "pcf":
                if minmax:  # the Hi-stencil rebuilt from what the single-tap pass wrote
                    simple_held.append(ds)
                    coarse = hiz_state.Coarse(coarse.z, hiz_state.HiStencil.from_stencil(ds.stencil, tile, "EQUAL", 0))
                md = draw_of(f"mask_cascade_{k}", shaders.cascade_pcf, True, params,
                             [RenderTarget(MASK, R8, w, h)], extra)
            run = run_draw(md, alu_fp16=alu_fp16, early_z=early_z)
            (masks if kind == "pcf" else simple).append(EvaluatedPass(md.name, run))
            if 0 in run.outputs:
                mask = run.outputs[0]
            ds, coarse = run.depth_stencil, run.hiz
            shaded = run.draw.coverage.mask
            overdraw += np.ones((h, w), np.int32) if shaded is None else shaded.astype(np.int32)
            rejected_tiles[md.name] = int(run.hiz_tiles_rejected)
            rejected_image += _rejected(md, run, tile)
        stencils.append(ds.stencil.copy())
    return Evaluated(cs, shadow, tuple(queries), tuple(masks), None, mask[..., 0], tuple(stencils),
                     overdraw, rejected_tiles, rejected_image, tile, tuple(before), tuple(simple),
                     tuple(simple_held), tuple(mm_gpu))


def _evaluate_fullscreen(p, cam, cs, shadow, map_texels, depth_tex, biases, tile, early_z: bool,
                         alu_fp16: bool) -> Evaluated:
    """The ``fullscreen`` method: one full-screen pass reading every cascade's shadow map, each
    pixel picking its cascade."""
    w, h, s, n = p.width, p.height, p.shadow_map_px, len(cs)
    rows = tuple(texel_rows(cam, c) for c in cs)
    textures = {"depth": TextureBinding("depth", D24S8, w, h)}
    texels = {"depth": depth_tex[..., None]}
    for c in cs:
        textures[f"shadow_map_{c.index}"] = TextureBinding(f"shadow_map_{c.index}", D24S8, s, s)
        texels[f"shadow_map_{c.index}"] = map_texels[c.index]
    draw = Draw("mask_fullscreen", shaders.fullscreen_pcf,
                {"view": view_constants(cam), "rows": rows, "biases": tuple(biases), "taps": p.pcf_taps},
                textures, texels, [RenderTarget(MASK, R8, w, h)], Coverage(w, h))
    run = run_draw(draw, alu_fp16=alu_fp16, early_z=early_z)
    ep = EvaluatedPass("mask_fullscreen", run)
    return Evaluated(cs, shadow, (None,) * n, (None,) * n, ep, run.outputs[0][..., 0],
                     (), np.ones((h, w), np.int32), {}, np.zeros(tiles.tile_grid(h, w, *tile), np.int32), tile)


@evaluation.cache(maxsize=32)
def _minmax_gpu(key: tuple, k: int, block_texels: int, source: str):
    """Cascade ``k``'s dilated min/max map made on the GPU from its shadow map ``source``."""
    codes, _ = _shadow_maps(key)[k]
    return reverse_hiz_minmax.minmax_passes(codes, block_texels, name=f"minmax{k}", source=source)


def _evaluate_on(p, machine: Machine) -> Evaluated:
    return evaluate(p, hiz_state.tile_px(machine, p.msaa), machine.early_z_per_pixel,
                    machine.has_fp16_alu)


def _reload_node(graph: FrameGraph, held: DepthStencil, p) -> None:
    """The reverse reload (Hi-Z GREATER from the scene's depth), costed per machine."""
    def cost(machine, level, listener):
        r = hiz_reload.reload(machine, held, "GREATER", p.msaa, level)
        return [PassCost("hiz_reload_greater", (r.cost,))]

    graph.gpu("hiz_reload_greater", reads=("scene_depth",), writes=("hiz_reverse",), cost=cost)


def _depth_only_node(graph: FrameGraph, ep: EvaluatedPass, *, writes=(), reads=(), query=None,
                     predicate=None) -> None:
    """A depth-only draw (NULL pixel shader, not listed) as a pass, its query counted from its run."""
    counted = None if query is None else queries.count(query, ep.run)
    graph.gpu(ep.name, reads=reads, writes=writes, draws=(ep,), query=counted, predicate=predicate)


def _stencil_reload_node(graph: FrameGraph, name: str, held: DepthStencil, p,
                         predicate: str | None = None) -> None:
    """The Hi-stencil (EQUAL 0) rebuilt from ``held``'s stencil, costed; it writes ``name``'s
    resource, which the passes meeting it read."""
    def cost(machine, level, listener):
        r = hiz_reload.reload_stencil(machine, held, "EQUAL", 0, p.msaa, level)
        return [PassCost(name, (r.cost,))]

    graph.gpu(name, reads=(), writes=(name,), cost=cost, predicate=predicate)


def frame_graph(p, machine: Machine) -> tuple[FrameGraph, dict, Evaluated]:
    """The frame on ``machine``: shadow maps, the reload, the query draws and the mask passes,
    in the order the method and ``conditional`` give; the mask is the output."""
    ev = _evaluate_on(p, machine)
    _, gb = scene_depth(p.scene_name, p.width, p.height)
    graph = FrameGraph(NAME)
    s = p.shadow_map_px
    graph.resource("scene_depth", TEXTURE)
    graph.resource(MASK, TARGET, R8, p.width, p.height)
    cuboids = p.method != "fullscreen"
    shared = cuboids and p.conditional
    map_name = (lambda k: "shadow_map") if shared else (lambda k: f"shadow_map_{k}")
    for k in range(len(ev.cascades)):
        graph.resource(map_name(k), TEXTURE, D24S8, s, s)
    mask_reads = ("scene_depth",)
    if p.method in ("cuboid_reverse", "cuboid_reverse_minmax"):
        held = DepthStencil(D24S8.dequantize(gb.depth_d24), np.zeros(gb.depth_d24.shape, np.uint8))
        _reload_node(graph, held, p)
        mask_reads += ("hiz_reverse",)
    if not shared:
        for sp in ev.shadow:
            _depth_only_node(graph, sp, writes=(sp.name,))
    if not cuboids:
        graph.gpu(ev.fullscreen.name, ev.fullscreen,
                  reads=mask_reads + tuple(sp.name for sp in ev.shadow), kinds={MASK: TARGET})
    else:
        for k, (qp, mp) in enumerate(zip(ev.queries, ev.masks)):
            pred = None
            reads = mask_reads
            if k:
                _stencil_reload_node(graph, f"hi_stencil_reload_{k}", ev.held_before[k], p)
                reads = mask_reads + (f"hi_stencil_reload_{k}",)
            if qp is not None:
                pred = f"cuboid{k}_query"
                _depth_only_node(graph, qp, reads=reads, query=pred)
                _depth_only_node(graph, ev.shadow[k], writes=(map_name(k),), predicate=pred)
            if ev.simple and ev.simple[k] is not None:  # min/max: its map, the single-tap pass
                mm = ev.minmax[k]
                for ep, io in zip(mm.passes, mm.resources):
                    graph.gpu(ep.name, ep, reads=io.reads, writes=io.writes, predicate=pred)
                graph.gpu(ev.simple[k].name, ev.simple[k], reads=reads + mm.outputs,
                          kinds={MASK: TARGET}, predicate=pred)
                _stencil_reload_node(graph, f"hi_stencil_reload_{k}_pcf", ev.simple_held[k], p, pred)
                reads = mask_reads + (f"hi_stencil_reload_{k}_pcf",)
            graph.gpu(mp.name, mp, reads=reads + (map_name(k),), kinds={MASK: TARGET},
                      predicate=pred)
    # The mask is written in place by every mask pass (a TARGET) and then sampled by the
    # lighting: the graph resolves a delivered TEXTURE only, so its final kind is set to that.
    graph.resources[MASK] = replace(graph.resources[MASK], kind=TEXTURE)
    graph.output(MASK)
    n = max(1, len(ev.cascades))  # an image holds [0, 1]: counts over the cascade count
    images = {"shadow_mask": ev.mask, "overdraw": ev.overdraw.astype(np.float32) / n,
              "hiz_rejected_tiles": np.kron(ev.rejected_image, np.ones(ev.tile[::-1], np.int32))
              [: p.height, : p.width].astype(np.float32) / n}
    for k, st in enumerate(ev.stencils):
        images[f"stencil_after_cascade_{k}"] = st.astype(np.float32)
    return graph, images, ev


def overdraw_histogram(overdraw: np.ndarray) -> dict[str, int]:
    """Pixels by the number of mask-pass fragments shaded on them."""
    counts = np.bincount(overdraw.ravel().astype(np.int64))
    return {str(i): int(c) for i, c in enumerate(counts) if c}


def run(p, machine: Machine, level: str, listener=None) -> FrameResult:
    """Cost the CSM mask of ``p`` on ``machine`` at ``level``."""
    graph, images, ev = frame_graph(p, machine)
    notes = {"overdraw_histogram": overdraw_histogram(ev.overdraw),
             "images": "overdraw and hiz_rejected_tiles are counts over the cascade count "
                       "(mask passes shading a pixel; mask passes rejecting its tile)",
             "hiz_tiles_rejected": ev.rejected_tiles,
             "cascade_pixels": [int((st > 0).sum()) - (int((ev.stencils[k - 1] > 0).sum()) if k else 0)
                                for k, st in enumerate(ev.stencils)],
             "input": "the scene's depth buffer (its G-buffer pass is not costed here)"}
    if p.method == "fullscreen" and p.conditional:
        notes["conditional"] = "no effect on fullscreen: every shadow map is resident (one per cascade)"
    frame = run_graph(graph, machine, level, asdict(p), images, listener, notes=notes)
    if p.method != "fullscreen" and not p.conditional:
        empty = [k for k, mp in enumerate(ev.masks)
                 if int(np.asarray(mp.run.rop_mask if mp.run.rop_mask is not None else
                                   (mp.run.draw.coverage.mask if mp.run.draw.coverage.mask is not None
                                    else True)).sum()) == 0]
        frame.notes["unconditional_waste_ms"] = {
            f"cascade_{k}": sum(frame.pass_ms(pc) for pc in frame.passes if pc.name == f"shadow_map_{k}")
            for k in empty}
    return frame
