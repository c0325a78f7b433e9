"""Lighting from the culling read-back: one draw per light type, tile and constant-store load.

This is the talk's "I Need a Light" loop as the CPU job issues it: for each light type present,
for each tile the culling found lights of that type in, the tile's lights are regrouped into
the pixel-shader constants, the aL loop counter is set to their number, and one additive draw
covers the tile (a 32x32 quad; the screen's edge tiles are smaller). Every draw is evaluated on
its own rectangle with the tile's own lights and adds into the fp16 lighting buffer through the
blend unit (``blend="add"``): the buffer is rounded to fp16 after every draw's add, as the
hardware blends at the target's precision (``accumulate``); draws of one light type and light
count share their trace and scheduled program.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpusim.io import progress
from gpusim.draws.capabilities import holds_half
from gpusim.draws import evaluation
from gpusim.draws.draw import Draw, DrawRun, LineCache, RenderTarget, executed_fetches, run_draw
from gpusim.shader.compiler import run as compiled
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.shader.lang import EvalBackend, trace_shader
from gpusim.units.coverage import Coverage
from passes.tiled_deferred import lighting_shaders as shaders

LIGHT_CONSTANT_GROUPS = 2
"""Constant groups written before each tile's light draw: the lights' parameters and the loop
counter (the talk: "we regroup and set the light parameters to the pixel shader constants, we
setup the shader loop counter and we additively render lights with a single draw call"): on
Xenos each costs ``constant_group_clk`` on the draw's front end (xsdk M39)."""

HDR_FORMAT = "A16B16G16R16F"


@dataclass
class TileDraw:
    kind: str
    tile: int
    run: object  # gpusim.draws.draw.DrawRun


@dataclass(frozen=True)
class Inputs:
    """What every light draw reads: the G-buffer textures and the shader's camera constants."""

    textures: dict
    texels: dict
    width: int
    height: int
    kz: float
    kw: float
    tan_half: tuple[float, float]


def gbuffer_inputs(gb) -> Inputs:
    """The light draws' textures and texels from G-buffer ``gb``; traced only
    (``gpusim.draws.evaluation``: a level that reads no pixel) zero texels of their sizes, which
    no draw evaluates."""
    W, H = gb.width, gb.height
    cam = gb.camera
    fmt = {k: get_format(f) for k, f in (("depth", "D24S8"), ("normal", "A8R8G8B8"),
                                          ("albedo", "A8R8G8B8"))}
    tex = {k: TextureBinding(k, f, W, H) for k, f in fmt.items()}
    tan_y = math.tan(0.5 * cam.fov_y_rad)
    if not evaluation.pixels():
        texels = {k: np.zeros((H, W, f.channels), np.float32) for k, f in fmt.items()}
        return Inputs(tex, texels, W, H, cam.kZ, cam.kW, (tan_y * cam.aspect, tan_y))
    alb = np.concatenate([gb.albedo, np.full((H, W, 1), 0.3, np.float32)], axis=-1)
    nrm = np.concatenate([gb.normal_view * 0.5 + 0.5, np.ones((H, W, 1), np.float32)], axis=-1)
    texels = {"depth": fmt["depth"].round_trip(gb.depth()[..., None]),
              "normal": fmt["normal"].round_trip(nrm), "albedo": fmt["albedo"].round_trip(alb)}
    return Inputs(tex, texels, W, H, cam.kZ, cam.kW, (tan_y * cam.aspect, tan_y))


def light_params(inputs: Inputs, kind: str, specular: bool, lights: list[dict], indexing: str,
                 tests: str = "cone_spec") -> dict:
    """The light shader's parameters for one draw of ``lights`` (one constant-store load);
    ``tests``: the light's tests that branch (``shaders.LIGHT_TESTS``)."""
    return {"kind": kind, "specular": specular, "count": len(lights),
            "constants": shaders.light_constants(kind, lights), "kz": inputs.kz, "kw": inputs.kw,
            "tan_half": inputs.tan_half, "indexing": indexing, "tests": tests}


def evaluate_tiles(inputs: Inputs, lights: list[dict], visible: np.ndarray, tiles_x: int, tile_px: int,
                   per_draw: dict[str, int], specular: bool, indexing: str, tests: str = "cone_spec"
                   ) -> tuple[np.ndarray, list[TileDraw]]:
    """Every tile's light draws (``visible``: tiles x lights, from the culling) and the summed
    HDR image they compute. The draws of one light type and light count differ only in their
    rectangle and constants: they are evaluated together (``run_tile_draws``), each pixel with
    its own tile's lights, giving every draw exactly what its own evaluation would."""
    W, H = inputs.width, inputs.height
    kinds = np.array([lt["kind"] for lt in lights])
    table = {kind: _light_table(kind, lights, kinds) for kind in shaders.LIGHT_TYPES}
    plan: list[tuple[str, int, Draw]] = []
    for t in range(visible.shape[0]):
        j, i = divmod(t, tiles_x)
        x0, y0 = i * tile_px, j * tile_px
        w, h = min(tile_px, W - x0), min(tile_px, H - y0)
        if w <= 0 or h <= 0:
            continue
        seen = np.flatnonzero(visible[t])
        for kind in shaders.LIGHT_TYPES:
            ids = seen[kinds[seen] == kind]
            for c in range(0, len(ids), per_draw[kind]):
                chunk = ids[c:c + per_draw[kind]]
                sp = {**light_params(inputs, kind, specular, [], indexing, tests), "count": len(chunk),
                      "constants": table[kind][chunk].reshape(-1, 4)}
                name = f"light_{kind}{'_spec' if specular else ''}"
                plan.append((kind, t, Draw(name, shaders.light, sp, inputs.textures, inputs.texels,
                                           [RenderTarget("hdr", get_format(HDR_FORMAT), w, h, "add")],
                                           Coverage(w, h), viewport=(x0, y0, W, H),
                                           constant_groups=LIGHT_CONSTANT_GROUPS)))
    groups: dict[tuple[str, int], list[int]] = {}
    for n, (kind, _, draw) in enumerate(plan):
        groups.setdefault((kind, draw.params["count"]), []).append(n)
    runs: list = [None] * len(plan)
    for (kind, count), members in progress.bar(list(groups.items()), desc="tile light draws",
                                               unit="group"):
        first = plan[members[0]][2]
        trace = trace_shader(first.name, shaders.light, inputs.textures, **first.params)
        programs: dict = {}
        for b in range(0, len(members), BATCH_DRAWS):
            batch = members[b:b + BATCH_DRAWS]
            for n, run in zip(batch, run_tile_draws([plan[n][2] for n in batch], trace, programs,
                                                    "constants", tile_px)):
                runs[n] = run
    _share_fetch_lines(runs)
    hdr = accumulate(runs, W, H)
    return hdr[..., :3], [TileDraw(kind, t, run) for (kind, t, _), run in zip(plan, runs)]


def accumulate(runs: list[DrawRun], width: int, height: int) -> np.ndarray:
    """The lighting buffer after the additive tile draws ``runs`` (in issue order, each holding
    its shader's unrounded output, ``run_tile_draws``): cleared to 0, each draw's output added to
    what its rectangle holds and rounded to the target's format (fp16) there, as the blend unit
    does. Each run's output becomes what its rectangle holds after it (``DrawRun.outputs``)."""
    fmt = get_format(HDR_FORMAT)
    hdr = np.zeros((height, width, runs[0].outputs[0].shape[-1] if runs else 3), np.float32)
    for run in runs:
        x0, y0 = run.draw.viewport[:2]
        ys = slice(y0, y0 + run.draw.coverage.height)
        xs = slice(x0, x0 + run.draw.coverage.width)
        hdr[ys, xs] = run.outputs[0] = fmt.round_trip(hdr[ys, xs] + run.outputs[0])
    return hdr


BATCH_DRAWS = 64  # tile draws evaluated together: big enough to amortise, small enough to stay in cache


def _light_table(kind: str, lights: list[dict], kinds: np.ndarray) -> np.ndarray:
    """(lights, registers per light, 4): each light's constants (rows of the other kinds'
    lights left zero), so that a chunk's constants are the rows of its light indices."""
    per = shaders.CONSTS_PER_LIGHT[kind]
    out = np.zeros((len(lights), per, 4), np.float32)
    ids = np.flatnonzero(kinds == kind)
    if len(ids):
        out[ids] = shaders.light_constants(kind, [lights[k] for k in ids]).reshape(len(ids), per, 4)
    return out


def _compiled_batch(d0: Draw, batched: str, stacked: np.ndarray, tile_px: int, n: int,
                    uv: np.ndarray, rows: np.ndarray):
    """The packed evaluation by the shader's compiled kernel (``gpusim.shader.compiler``): the
    shader recorded with the first draw's constants, each draw's own in the batched array's
    registers; None where it does not compile (the interpreter then evaluates the batch)."""
    prog = compiled.program(d0.name, d0.shader, d0.textures, **d0.params)
    if prog is None:
        return None
    consts = compiled.batched_constants(prog, d0.params[batched], stacked)
    if consts is None:
        return None
    return compiled.evaluate(prog, d0.textures, d0.texels, tile_px, n * tile_px,
                             uv=uv.reshape(n * tile_px, tile_px, 2), constants=consts,
                             const_rows=rows.astype(np.int32))


def run_tile_draws(draws: list[Draw], trace, programs: dict, batched: str, tile_px: int) -> list[DrawRun]:
    """``run_draw`` of many draws of one shader that differ only in their viewport rectangle
    (at most ``tile_px`` square, no coverage mask, no render state) and in the constant array passed as
    parameter ``batched``: one evaluation over their rectangles packed one below the other
    (each padded to ``tile_px`` square), every pixel with its own screen uv (the float32
    arithmetic of ``EvalBackend._uv``) and its own draw's constants (batched constants), cut
    back into one ``DrawRun`` per draw with the outputs, fetch coordinates and a0 indices its
    own evaluation gives. The draws share ``trace`` and ``programs``. A blended target's output
    is left as the shader's float32 value, for the caller to blend in issue order (``accumulate``).
    Traced only (``gpusim.draws.evaluation``, a level that reads no pixel): each draw's
    ``run_draw``, its trace and coverage, no pixel evaluated."""
    if not evaluation.pixels():
        return [run_draw(d, trace, programs, alu_fp16=False if holds_half(trace) else None)
                for d in draws]
    d0, n = draws[0], len(draws)
    sw, sh = d0.viewport[2:]
    local = np.arange(tile_px, dtype=np.float32)
    x0 = np.array([np.float32(d.viewport[0] + 0.5) for d in draws], np.float32)
    y0 = np.array([np.float32(d.viewport[1] + 0.5) for d in draws], np.float32)
    uv = np.empty((n, tile_px, tile_px, 2), np.float32)
    uv[..., 0] = ((local[None, :] + x0[:, None]) / np.float32(max(sw, 1)))[:, None, :]
    uv[..., 1] = ((local[None, :] + y0[:, None]) / np.float32(max(sh, 1)))[:, :, None]
    rows = np.repeat(np.arange(n), tile_px * tile_px).reshape(n * tile_px, tile_px)
    stacked = np.stack([d.params[batched] for d in draws])
    sh_ = _compiled_batch(d0, batched, stacked, tile_px, n, uv, rows)
    if sh_ is None:
        sh_ = EvalBackend(d0.name, d0.textures, d0.texels, tile_px, n * tile_px,
                          uv=uv.reshape(n * tile_px, tile_px, 2), const_rows=rows)
        sh_.run(d0.shader, **{**d0.params, batched: stacked})
    executed = executed_fetches(d0.name, trace, len(sh_.fetch_coords))
    outs = {}
    for i, rt in enumerate(d0.targets):
        if i in sh_.outputs:
            data = np.broadcast_to(sh_.outputs[i], (n * tile_px, tile_px, sh_.outputs[i].shape[-1]))
            data = data[..., : rt.format.channels]
            data = rt.format.round_trip(data) if rt.blend == "none" else np.array(data, np.float32)
            outs[i] = data.reshape(n, tile_px, tile_px, -1)
    coords = [(u.reshape(n, tile_px, tile_px), v.reshape(n, tile_px, tile_px)) for u, v in sh_.fetch_coords]
    a0 = {k: [a.reshape(n, tile_px, tile_px) for a in trips] for k, trips in sh_.a0_indices.items()}
    masks = {b: [m.reshape(n, tile_px, tile_px) for m in runs] for b, runs in sh_.branch_masks.items()}
    fp16 = False if holds_half(trace) else None  # evaluated at fp32
    out = []
    for r, d in enumerate(draws):
        w, h = d.coverage.width, d.coverage.height

        def cut(a, r=r, w=w, h=h):
            return a[r] if (w, h) == (tile_px, tile_px) else np.ascontiguousarray(a[r, :h, :w])
        out.append(DrawRun(d, trace, {i: cut(o) for i, o in outs.items()},
                           [(cut(u), cut(v)) for u, v in coords], programs,
                           {k: [cut(a) for a in trips] for k, trips in a0.items()},
                           fetch_entry_ops=executed,
                           branch_masks={b: [cut(m) for m in runs] for b, runs in masks.items()},
                           alu_fp16=fp16))
    return out


def _share_fetch_lines(runs: list[DrawRun]) -> None:
    """Draws on one tile fetch the G-buffer at the same coordinates (the fetches precede the
    light loop): they get the same coordinate arrays and one store of the lines counted from
    them (``LineCache.fetch`` and ``distinct``), so each tile's lines are counted once, whichever
    of its draws is costed first. Only draws whose fetch ops (texture, filter, in entry order)
    and coordinates are equal share."""
    first: dict[tuple, DrawRun] = {}
    for run in runs:
        ops = {op.id: op for op in run.trace.ops}
        key = (run.draw.viewport, tuple((ops[o].texture, ops[o].filter, ops[o].address)
                                        for o in run.fetch_entry_ops))
        base = first.setdefault(key, run)
        if base is run or not all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
                                  for a, b in zip(base.fetch_coords, run.fetch_coords)):
            continue
        run.fetch_coords = base.fetch_coords
        run.lines = LineCache(fetch=base.lines.fetch, distinct=base.lines.distinct)


def tile_batches(draws: list[TileDraw], specular: bool) -> list[tuple[str, DrawRun]]:
    """The tile draws in issue order, each named by its light type's pass (``light_<kind>``,
    ``_spec`` with specular): the frame graph costs them one by one and sums each pass
    (``gpusim.cost.batches.cost_draw_batches``)."""
    suffix = "_spec" if specular else ""
    return [(f"light_{d.kind}{suffix}", d.run) for d in draws]
