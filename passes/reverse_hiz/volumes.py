"""``reverse_hiz``'s volumes part: point-light volumes drawn in front of, behind and around
surfaces (the talk's cases A, B, C, "Volume Rendering (2/)" and "Reverse Hi-Z (3/)"), by
``volume_method``:

- ``front``: each volume's front faces (cull back), depth LESS_EQUAL against the scene's depth,
  no write, meeting the scene's Hi-Z in the LESS direction. A volume in front of every surface
  (A) passes the depth test and every pixel it covers is shaded for nothing (its surface points
  lie outside the sphere); one behind a surface (B) is rejected by Hi-Z; one around a surface (C)
  shades its pixels and the inside ones add light.
- ``reverse``: Hi-Z reloaded in reverse (``gpusim.cost.hiz_reload.reload``, a pass of the frame), then
  each volume's back faces (cull front), depth GREATER_EQUAL. The cases trade: A's back faces lie
  in front of the surface and Hi-Z rejects them; B's lie behind it and are shaded for nothing; C
  shades the pixels whose surface lies in front of its back faces. A camera inside a volume
  still lights what the volume holds (its back faces cover the screen; ``front`` draws nothing,
  its front faces behind the eye).
- ``reverse_query``: the talk's trick: each volume's front faces drawn first, depth-only with an
  occlusion query (``gpusim.graph.query``), then the reverse reload, then each back-face light pass
  predicated on its query: B's query passes nothing and its pass is not issued.

The scene's depth buffer (``gpusim.scene.raster.render``) is the input: the G-buffer a deferred
renderer holds when its lights are drawn (its costs are not this technique's). Every light pass
adds into one fp16 target (A16B16G16R16F, blend add) in the order of ``VOLUMES``, so every method
adds the same contributions in the same order; ``reference_lit`` is the float64 brute force
(per pixel, the sum over lights of the contribution where the surface point is inside the
sphere). The draws are evaluated per machine (its Hi-Z tile, ``machine.early_z_per_pixel``: the
shaded pixels differ, what is written does not).

Reported per volume and per case (``notes["volumes"]``, ``notes["cases"]``, ``volume_table``):
pixels covered, shaded, contributing (inside the sphere and through the depth test), shaded but
wasted, Hi-Z tiles rejected of those touched, ms. Images: ``lit`` (the accumulation), ``wasted``
(per pixel, the volumes that shaded it for nothing), ``depth``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from gpusim.draws import evaluation
from gpusim.cost import hiz_reload
from gpusim.draws import hiz_state
from gpusim.graph import query
from gpusim.draws.draw import Draw, DrawRun, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.graph.execute import run_graph
from gpusim.records.frame import FrameResult, PassCost
from gpusim.draws.geometry import Polyhedron, light_volume
from gpusim.draws.geometry_draw import geometry_draw, rasterize_triangles
from gpusim.graph.frame_graph import TARGET, TEXTURE, FrameGraph
from gpusim.machines import Machine
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.draws.render_state import AlphaTest, DepthState, DepthStencil, RenderState, compare, d24
from gpusim.records.rows import Row
from gpusim.shader.formats import get_format
from gpusim.units.coverage import Coverage
from passes.reverse_hiz import volumes_shaders as shaders
from passes.reverse_hiz.light_volumes import (CASE_DOC, CASES, OFF_SCREEN, VOLUMES, Reference, Volume,
                                             light_constants, observed_cases, reference_lit, scene_inputs)
from passes.tiled_deferred.lights import gbuffer_inputs

METHODS = ("front", "reverse", "reverse_query")
HDR = get_format("A16B16G16R16F")
D24S8 = get_format("D24S8")
RELOAD_PASS = "hiz_reload"


# -- prediction rows (no published figure) ---------------------------------------------------

VOLUME_PREDICTIONS: list[Row] = [
    row for machine in ("x360", "ps3") for row in
    [Row(f"reverse_hiz.volumes.{m}.{machine}.total_ms", {"part": "volumes", "volume_method": m},
         machine, "total_ms") for m in METHODS]
    + [Row(f"reverse_hiz.reload.{machine}.ms", {"part": "volumes", "volume_method": "reverse"},
           machine, "reload_ms")]]
"""Predictions of the volumes part: each method's frame, and the reverse reload alone (machine
by machine: a machine's methods share its evaluations)."""


def volumes_metric(frame: FrameResult, name: str) -> float:
    """A prediction row's metric: ``reload_ms`` the reverse reload pass alone, else the frame's
    total ms."""
    if name == "reload_ms":
        return sum(frame.pass_ms(p) for p in frame.passes if p.name == RELOAD_PASS)
    return frame.total_ms


def volumes_metric_steps(frame: FrameResult, name: str) -> list:
    """The steps whose largest names a row's bottleneck: the reload's for ``reload_ms``."""
    if name == "reload_ms":
        return [s for p in frame.passes if p.name == RELOAD_PASS for s in p.steps]
    return frame.steps


# -- evaluation ------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class VolumeRun:
    """One volume's evaluated draws: its light draw, the pixels its faces cover (before the
    coarse test) and, for ``reverse_query``, its front faces' query draw."""

    volume: Volume
    light: EvaluatedPass
    covered: np.ndarray  # (H, W) bool
    query: EvaluatedPass | None = None

    def counts(self, issued: bool = True) -> dict:
        """Pixels covered, shaded, contributing, wasted and Hi-Z tiles of its light draw (all
        zero but ``covered_px`` when the pass is not issued)."""
        run = self.light.run
        shaded = int(run.draw.coverage.pixels) if issued else 0
        contributing = int(query.passed_mask(run).sum()) if issued else 0
        return {"covered_px": int(self.covered.sum()), "shaded_px": shaded,
                "contributing_px": contributing, "wasted_px": shaded - contributing,
                "tiles_rejected": int(run.hiz_tiles_rejected) if issued else 0,
                "tiles_touched": int(run.hiz_tiles_touched) if issued else 0}


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A method's draws on one Hi-Z tile size: the runs per volume, the coarse state the light
    draws met, and the images."""

    method: str
    tile: tuple[int, int]
    runs: tuple[VolumeRun, ...]
    held: DepthStencil
    lit: np.ndarray  # (H, W, 3) float32 at fp16


def _mask(cov) -> np.ndarray:
    return np.ones((cov.height, cov.width), bool) if cov.mask is None else np.asarray(cov.mask, bool)


def _state(method: str, samples: int, *, query_draw: bool = False) -> RenderState:
    if method == "front" or query_draw:
        depth, cull = DepthState("LESS_EQUAL", False), "back"
    else:
        depth, cull = DepthState("GREATER_EQUAL", False), "front"
    alpha = AlphaTest() if query_draw else AlphaTest("GREATER", 0.0)
    return RenderState(depth=depth, alpha_test=alpha, cull=cull, msaa_samples=samples)


@evaluation.cache(maxsize=2)
def light_draws(scene: str, width: int, height: int, samples: int, faces: str,
                tile: tuple[int, int], early_z: bool, alu_fp16: bool,
                volumes: tuple[Volume, ...]) -> tuple[tuple[VolumeRun, ...], np.ndarray]:
    """Every volume's light draw, in order, accumulating into one fp16 target: ``faces`` "front"
    (LESS_EQUAL against the scene's Hi-Z) or "back" (GREATER_EQUAL after the reverse reload),
    on ``tile`` Hi-Z tiles: (the runs, which keep no outputs, and the lit image (H, W, 3))."""
    gb, inputs, held = scene_inputs(scene, width, height)
    direction = "LESS" if faces == "front" else "GREATER"  # the scene's, or what the reload leaves
    coarse = hiz_state.Coarse(hiz_state.HiZ.from_depth(held.depth, tile, direction))
    state = _state("front" if faces == "front" else "reverse", samples)
    target = RenderTarget("lit", HDR, width, height, blend="add", write_mask="rgb")
    zero = np.zeros((height, width, HDR.channels), np.float32)
    draws = []
    for v in volumes:
        light, colour = light_constants(gb.camera, v)
        params = {"light": light, "colour": colour, "kz": inputs.kz, "kw": inputs.kw,
                  "tan_half": inputs.tan_half}
        draws.append(geometry_draw(f"{v.name}_light", shaders.point_light, v.polyhedron, gb.camera,
                                   state, params=params, textures=inputs.textures,
                                   texels=inputs.texels, targets=[target], dest={0: zero},
                                   depth_stencil=held, hiz=coarse))
    runs, lit = [], zero
    for d in draws:
        runs.append(run_cropped(replace(d, dest={0: lit}), early_z=early_z, alu_fp16=alu_fp16))
        lit = runs[-1].outputs[0]
    out = tuple(VolumeRun(v, EvaluatedPass(f"{v.name}_light", _light(r)), _mask(d.coverage))
                for v, d, r in zip(volumes, draws, runs))
    return out, lit[..., :3]


def _light(run: DrawRun) -> DrawRun:
    """A light run as it is kept: without the full fp16 buffer it wrote and read (the chain's
    end is the lit image; eleven 720p buffers would be held for nothing)."""
    return replace(run, outputs={}, draw=replace(run.draw, dest={}))


CROP_ALIGN_PX = (32, 16)
"""The crop of a light draw's evaluation starts on multiples of these and of the draw's Hi-Z
tile (``crop_align``), so that every Hi-Z tile, shader vector and RSX quad block lies whole
inside or outside it."""


def crop_align(coarse) -> tuple[int, int]:
    """The crop's alignment for a draw with ``coarse`` state: ``CROP_ALIGN_PX`` (a multiple of
    the built-in machines' Hi-Z tiles at every MSAA), widened to a multiple of a machine
    variant's Hi-Z tile (``hiz_tile_w_px = 24`` crops on multiples of 96 px)."""
    ax, ay = CROP_ALIGN_PX
    if coarse is None or coarse.z is None:
        return ax, ay
    return math.lcm(ax, coarse.z.tile_w_px), math.lcm(ay, coarse.z.tile_h_px)


def run_cropped(d: Draw, *, early_z: bool, alu_fp16: bool) -> DrawRun:
    """``run_draw`` of a full-screen geometry draw that tests but writes no depth, evaluated over
    its covered pixels' bounding rectangle only (aligned to ``CROP_ALIGN_PX``) and given back as
    the full-screen run: its outputs, coverage, fetch coordinates (zero where not covered) and
    test records are the full draw's, so it is costed as the full draw. The evaluation is the
    cost of a run: a volume covering a tenth of the screen evaluates a tenth."""
    H, W = d.coverage.height, d.coverage.width
    mask = _mask(d.coverage)
    if d.state.depth.write or d.state.stencil.writes or not mask.any() or d.viewport is not None:
        return run_draw(d, alu_fp16=alu_fp16, early_z=early_z)
    ys, xs = np.nonzero(mask)
    ax, ay = crop_align(d.hiz)
    x0, y0 = xs.min() // ax * ax, ys.min() // ay * ay
    x1, y1 = min(W, -(-(xs.max() + 1) // ax) * ax), min(H, -(-(ys.max() + 1) // ay) * ay)
    w, h = x1 - x0, y1 - y0
    box = (slice(y0, y1), slice(x0, x1))
    hs = d.depth_stencil
    coarse = d.hiz
    if coarse is not None and coarse.z is not None:
        z = coarse.z
        tiles_box = (slice(y0 // z.tile_h_px, -(-y1 // z.tile_h_px)),
                     slice(x0 // z.tile_w_px, -(-x1 // z.tile_w_px)))
        coarse = hiz_state.Coarse(replace(z, bound=z.bound[tiles_box], width=w, height=h))
    crop = replace(d, coverage=Coverage(w, h, mask[box]), viewport=(x0, y0, W, H),
                   targets=[replace(t, width=w, height=h) for t in d.targets],
                   dest={i: v[box] for i, v in d.dest.items()},
                   depth_stencil=None if hs is None else DepthStencil(hs.depth[box], hs.stencil[box]),
                   hiz=coarse, fragment_depth=None if d.fragment_depth is None else d.fragment_depth[box])
    r = run_draw(crop, alu_fp16=alu_fp16, early_z=early_z)

    def full(a, fill=0):
        out = np.full((H, W) + a.shape[2:], fill, a.dtype)
        out[box] = a
        return out

    outputs = {i: _paste(d.dest[i], o, box) if i in d.dest else full(o) for i, o in r.outputs.items()}
    run = DrawRun(replace(d, coverage=Coverage(W, H, full(_mask(r.draw.coverage), False))), r.trace,
                  outputs, [(full(u), full(v)) for u, v in r.fetch_coords], r.programs,
                  fetch_entry_ops=r.fetch_entry_ops,
                  depth_stencil=None if r.depth_stencil is None else hs, tested_px=r.tested_px,
                  rop_mask=None if r.rop_mask is None else full(r.rop_mask, False),
                  hiz=d.hiz if r.hiz is not None else None, hiz_tiles_rejected=r.hiz_tiles_rejected,
                  hiz_tiles_touched=r.hiz_tiles_touched, alu_fp16=r.alu_fp16, early_z=r.early_z,
                  evaluated=r.evaluated)
    if r.a0_indices or r.branch_masks:
        raise GpusimError(f"draw {d.name}: a cropped run keeps no a0 indices or branch masks")
    return run


def _paste(dest: np.ndarray, part: np.ndarray, box) -> np.ndarray:
    out = dest.copy()
    out[box] = part
    return out


@evaluation.cache(maxsize=2)
def query_draws(scene: str, width: int, height: int, samples: int, tile: tuple[int, int],
                early_z: bool, volumes: tuple[Volume, ...]) -> tuple[EvaluatedPass, ...]:
    """Every volume's front faces, depth-only (LESS_EQUAL, no write) against the scene's Hi-Z
    on ``tile`` tiles: the draws its occlusion query counts."""
    gb, _, held = scene_inputs(scene, width, height)
    less = hiz_state.Coarse(hiz_state.HiZ.from_depth(held.depth, tile, "LESS"))
    state = _state("front", samples, query_draw=True)
    out = []
    for v in volumes:
        d = geometry_draw(f"{v.name}_front", shaders.depth_only, v.polyhedron, gb.camera, state,
                          depth_stencil=held, hiz=less)
        out.append(EvaluatedPass(f"{v.name}_query", run_cropped(d, early_z=early_z, alu_fp16=False)))
    return tuple(out)


def evaluate(scene: str, width: int, height: int, samples: int, method: str, tile: tuple[int, int],
             early_z: bool, alu_fp16: bool, volumes: tuple[Volume, ...] = VOLUMES) -> Evaluation:
    """Every volume's draws for ``method`` on ``tile`` Hi-Z tiles (``reverse`` and
    ``reverse_query`` share their light draws)."""
    if method not in METHODS:
        raise GpusimError(f"reverse_hiz volumes: method {method!r} is not one of {', '.join(METHODS)}")
    if not volumes:
        raise GpusimError("reverse_hiz volumes: no volume to draw")
    faces = "front" if method == "front" else "back"
    runs, lit = light_draws(scene, width, height, samples, faces, tile, early_z, alu_fp16,
                                    volumes)
    if method == "reverse_query":
        queries = query_draws(scene, width, height, samples, tile, early_z, volumes)
        runs = tuple(replace(vr, query=q) for vr, q in zip(runs, queries))
    return Evaluation(method, tile, runs, scene_inputs(scene, width, height)[2], lit)


def forget_evaluations() -> None:
    """Drop the evaluated draws and references kept per parameter set (the scene's G-buffer is
    kept): for ``reverse_hiz.forget_evaluations``."""
    for f in (light_draws, query_draws, reference_lit):
        f.cache_clear()


def machine_evaluation(p, machine: Machine, volumes: tuple[Volume, ...] = VOLUMES) -> Evaluation:
    """The evaluation of ``p`` for ``machine``: its Hi-Z tile at ``p.msaa`` samples, its early Z
    and its ALU precision."""
    return evaluate(p.scene_name, p.width, p.height, p.msaa, p.volume_method,
                    hiz_state.tile_px(machine, p.msaa), machine.early_z_per_pixel,
                    machine.has_fp16_alu, tuple(volumes))


def frame_graph(p, ev: Evaluation) -> FrameGraph:
    """The frame: (``reverse_query``) every volume's front-face query, (``reverse``,
    ``reverse_query``) the reverse reload, then every volume's light pass, predicated on its
    query for ``reverse_query``; the lighting buffer is the output."""
    graph = FrameGraph("reverse_hiz")
    graph.resource("depth_buffer", TARGET, D24S8, p.width, p.height)
    graph.resource("lit", TARGET, HDR, p.width, p.height)
    graph.resource("hiz", TARGET)  # the coarse state the reload rebuilds: nothing to resolve
    for name in ("depth", "normal", "albedo"):
        graph.resource(f"gbuffer_{name}", TEXTURE)
    gbuffer = ("gbuffer_depth", "gbuffer_normal", "gbuffer_albedo")
    if ev.method == "reverse_query":
        for vr in ev.runs:
            graph.gpu(vr.query.name, vr.query, reads=("depth_buffer",), writes=(),
                      query=vr.query.name)
    if ev.method != "front":
        held, samples = ev.held, p.msaa

        def reload_cost(m, level, listener=None):
            return [PassCost(RELOAD_PASS, (hiz_reload.reload(m, held, "GREATER", samples, level).cost,))]

        graph.gpu(RELOAD_PASS, cost=reload_cost, reads=("depth_buffer",), writes=("hiz",))
    for vr in ev.runs:
        graph.gpu(vr.light.name, vr.light, reads=("depth_buffer", "hiz") + gbuffer,
                  predicate=vr.query.name if vr.query is not None else None)
    graph.output("lit")
    return graph


def _ms(frame: FrameResult, name: str) -> float:
    return sum(frame.pass_ms(q) for q in frame.passes if q.name == name)


def volume_notes(frame: FrameResult, ev: Evaluation, cases: dict[str, str]) -> tuple[list, dict]:
    """JSON-ready: per volume (its case as placed and as observed, whether its light pass was
    issued, its counts and ms: the light pass and its query's) and per case the sums."""
    issued = {q.name for q in frame.passes}
    per = []
    for vr in ev.runs:
        on = vr.light.name in issued
        row = {"volume": vr.volume.name, "case": vr.volume.case, "observed_case": cases[vr.volume.name],
               "issued": on, **vr.counts(on), "light_ms": _ms(frame, vr.light.name),
               "query_ms": 0.0 if vr.query is None else _ms(frame, vr.query.name),
               "predicate_ms": _ms(frame, f"{vr.light.name}_predicate")}
        if vr.query is not None:
            q = vr.query.run
            row["query_passed_px"] = int(query.passed_mask(q).sum())
            row["query_shaded_px"] = int(q.draw.coverage.pixels)
        row["ms"] = row["light_ms"] + row["query_ms"] + row["predicate_ms"]
        per.append(row)
    keys = ("covered_px", "shaded_px", "contributing_px", "wasted_px", "tiles_rejected",
            "tiles_touched", "ms")
    by_case = {c: {"volumes": sum(r["case"] == c for r in per), "what": CASE_DOC[c],
                   **{k: sum(r[k] for r in per if r["case"] == c) for k in keys}} for c in CASES}
    return per, by_case


def volume_table(frame: FrameResult):
    """A pandas view of a volumes frame: one row per volume (``notes["volumes"]``)."""
    import pandas as pd  # deferred: pandas is slow to import

    if "volumes" not in frame.notes:
        raise GpusimError(f"{frame.technique}: this frame has no volumes (part=volumes)")
    return pd.DataFrame(frame.notes["volumes"])


def check_volumes_params(p) -> None:
    """What the volumes part refuses beyond the shared parameters' checks."""
    if p.volume_method not in METHODS:
        raise GpusimError(f"reverse_hiz volumes: volume_method {p.volume_method!r} is not one of "
                          f"{', '.join(METHODS)}")


def run_volumes(p, machine: Machine, level: str, volumes: tuple[Volume, ...] = VOLUMES,
                listener=None) -> FrameResult:
    """Cost ``volumes`` (default: the cases of the ``volumes`` scene) by ``p.volume_method`` on
    ``machine`` at ``level``."""
    check_volumes_params(p)
    volumes = tuple(volumes)
    ev = machine_evaluation(p, machine, volumes)
    graph = frame_graph(p, ev)
    images = {"lit": ev.lit, "depth": ev.held.depth}
    frame = run_graph(graph, machine, level, asdict(p), images, listener)
    issued = {q.name for q in frame.passes}
    wasted = np.zeros(ev.held.shape, np.float32)
    for vr in ev.runs:
        run = vr.light.run
        if vr.light.name in issued:
            wasted += _mask(run.draw.coverage) & ~query.passed_mask(run)
        elif query.passed_mask(run).any():
            raise GpusimError(f"reverse_hiz volumes: {vr.light.name} is not issued but would "
                              f"have added light")
    frame.images["wasted"] = wasted
    ref = reference_lit(p.scene_name, p.width, p.height, volumes)
    per, by_case = volume_notes(frame, ev, observed_cases(p.scene_name, p.width, p.height, volumes, ref))
    frame.notes.update({"volume_method": ev.method, "hiz_tile_px": list(ev.tile), "volumes": per,
                        "cases": by_case, "reload_ms": _ms(frame, RELOAD_PASS)})
    return frame


def run(p, machine: Machine, level: str, listener=None) -> FrameResult:
    """``reverse_hiz`` with ``part = volumes``: the light volumes of ``VOLUMES``."""
    return run_volumes(p, machine, level, VOLUMES, listener)
