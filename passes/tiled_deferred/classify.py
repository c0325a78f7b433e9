"""Classification and GPU light culling for tiled deferred shading (the talk's DS and C passes).

DS: the 720p G-buffer is halved pass by pass (1280x720 -> 640x360 -> ... -> 40x23, one pixel per
32x32 tile) by ``tiled_classify_shaders``; each pass writes two MRTs that are resolved into the
textures the next pass reads. The 40x23 result is read back by the CPU, which builds each tile's
mini-frustum (sky tiles get none). C: one pixel per (group of 4 lights, tile) tests the lights'
spheres against the tile's frustum into an A8R8G8B8 texture, resolved and read back.

Everything here is evaluated once per G-buffer and light list (machine-independent); the costs
come from the same draws, declared on the technique's frame graph.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpusim.draws import evaluation
from gpusim.draws.capabilities import holds_half
from gpusim.draws.draw import Draw, DrawRun, RenderTarget, executed_fetches, run_draw
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.shader.lang import EvalBackend, trace_shader
from gpusim.units.coverage import Coverage
from passes.tiled_deferred import classify_shaders as shaders

BITS_FORMAT = "A8R8G8B8"
MINMAX_FORMAT = "G32R32F"
PLANES_FORMAT = "A32B32G32R32F"
CULL_FORMAT = "A8R8G8B8"


@dataclass(frozen=True)
class Classification:
    """The read-back 40x23 (for 720p) classification: per tile the permutation bits (R, G, B
    materials, A sky), the D24 depth range, and which tiles are all sky."""

    bits: np.ndarray  # (ty, tx, 4) bool
    zmin: np.ndarray  # (ty, tx) float32 D24 depth in [0, 1]
    zmax: np.ndarray
    tile_px: int

    @property
    def sky_tiles(self) -> np.ndarray:
        return ~self.bits[..., : shaders.MATERIAL_CHANNELS].any(axis=-1)

    @property
    def tiles(self) -> int:
        return int(self.zmin.size)

    @property
    def readback_bytes(self) -> int:
        per = get_format(BITS_FORMAT).bytes_per_texel + get_format(MINMAX_FORMAT).bytes_per_texel
        return self.tiles * per

    def permutations(self) -> dict[tuple[bool, ...], int]:
        """Tiles per material combination present (sky-only tiles left out)."""
        keys = self.bits[..., : shaders.MATERIAL_CHANNELS].reshape(-1, shaders.MATERIAL_CHANNELS)
        out: dict[tuple[bool, ...], int] = {}
        for k in map(tuple, keys):
            if any(k):
                out[k] = out.get(k, 0) + 1
        return out


def pass_sizes(width: int, height: int, tile_px: int) -> list[tuple[int, int]]:
    """Output sizes of the halving passes, from the first half size down to one pixel per tile."""
    steps = max(1, round(math.log2(tile_px)))
    out, w, h = [], width, height
    for _ in range(steps):
        w, h = -(-w // 2), -(-h // 2)
        out.append((w, h))
    return out


def _material_texels(gb) -> np.ndarray:
    """The normal target with the material id / 255 in its alpha (sky: ``SKY_ID``)."""
    ids = np.where(gb.sky, shaders.SKY_ID, np.minimum(gb.material, shaders.MATERIAL_CHANNELS - 1))
    nrm = np.concatenate([gb.normal_view * 0.5 + 0.5, (ids / 255.0)[..., None]], axis=-1)
    return get_format("A8R8G8B8").round_trip(nrm.astype(np.float32))


def evaluate_classification(gb, tile_px: int) -> tuple[tuple[EvaluatedPass, ...], Classification]:
    """The DS passes over ``gb`` (evaluated, with both MRTs resolved after each) and the result.
    Traced only (``gpusim.draws.evaluation``: a level that reads no pixel) nothing is read back:
    the classification is ``covered_classification``'s."""
    bits_f, mm_f = get_format(BITS_FORMAT), get_format(MINMAX_FORMAT)
    W, H = gb.width, gb.height
    tex = {"depth": TextureBinding("depth", get_format("D24S8"), W, H),
           "gbuffer": TextureBinding("gbuffer", get_format("A8R8G8B8"), W, H)}
    if evaluation.pixels():
        texels = {"depth": get_format("D24S8").round_trip(gb.depth()[..., None].astype(np.float32)),
                  "gbuffer": _material_texels(gb)}
    else:  # traced only: no draw reads them
        texels = {k: np.zeros((H, W, b.format.channels), np.float32) for k, b in tex.items()}
    shader = shaders.classify_first
    passes = []
    src_w, src_h = W, H
    for k, (w, h) in enumerate(pass_sizes(W, H, tile_px)):
        scale = (2.0 * w / src_w, 2.0 * h / src_h)
        targets = [RenderTarget("bits", bits_f, w, h), RenderTarget("minmax", mm_f, w, h)]
        draw = Draw(f"classify_{k + 1}_{w}x{h}", shader, {"uv_scale": scale}, tex, texels, targets,
                    Coverage(w, h))
        run = run_draw(draw)
        passes.append(EvaluatedPass(draw.name, run))
        tex = {"bits": TextureBinding("bits", bits_f, w, h),
               "minmax": TextureBinding("minmax", mm_f, w, h)}
        texels = {"bits": run.outputs[0], "minmax": run.outputs[1]}
        shader, src_w, src_h = shaders.classify_reduce, w, h
    bits, mm = passes[-1].run.outputs[0], passes[-1].run.outputs[1]
    if not passes[-1].run.evaluated:  # traced only: no read-back (``gpusim.draws.evaluation``)
        return tuple(passes), covered_classification(bits.shape[1], bits.shape[0], tile_px)
    result = Classification(bits > 0.5, mm[..., 0].astype(np.float32), mm[..., 1].astype(np.float32),
                            tile_px)
    return tuple(passes), result


def covered_classification(tiles_x: int, tiles_y: int, tile_px: int) -> Classification:
    """What a level that evaluates no pixel assumes the classification reads back: no tile is
    sky, each holds the default material alone, and each spans the whole depth range (D24 0 to
    1: the frustum from near to far)."""
    bits = np.zeros((tiles_y, tiles_x, 4), bool)
    bits[..., 0] = True
    return Classification(bits, np.zeros((tiles_y, tiles_x), np.float32),
                          np.ones((tiles_y, tiles_x), np.float32), tile_px)


def mini_frusta(cls: Classification, camera, width: int, height: int) -> np.ndarray:
    """The CPU's (tiles, 6, 4) float32 planes (unit normal pointing in, offset) of every tile,
    tile index ``j * tiles_x + i``: four sides through the eye and the tile's view-depth range.
    Sky tiles get an empty range (near past far), so no sphere passes them."""
    ty, tx = cls.zmin.shape
    t = cls.tile_px
    xs, ys = camera.x_scale, camera.y_scale
    with np.errstate(divide="ignore", invalid="ignore"):
        vz = lambda z: camera.kZ / (np.float64(z) - camera.kW)  # noqa: E731
        near, far = vz(cls.zmin), vz(cls.zmax)
    planes = np.zeros((ty, tx, shaders.FRUSTUM_PLANES, 4), np.float64)
    for j in range(ty):
        y1 = 1.0 - 2.0 * j * t / height
        y0 = 1.0 - 2.0 * min((j + 1) * t, height) / height
        for i in range(tx):
            x0 = 2.0 * i * t / width - 1.0
            x1 = 2.0 * min((i + 1) * t, width) / width - 1.0
            sides = np.array([[xs, 0.0, -x0], [-xs, 0.0, x1], [0.0, ys, -y0], [0.0, -ys, y1]])
            planes[j, i, :4, :3] = sides / np.linalg.norm(sides, axis=1, keepdims=True)
            if cls.sky_tiles[j, i] or not (np.isfinite(near[j, i]) and np.isfinite(far[j, i])):
                planes[j, i, 4] = (0.0, 0.0, 1.0, -1e30)
                planes[j, i, 5] = (0.0, 0.0, -1.0, -1e30)
            else:
                planes[j, i, 4] = (0.0, 0.0, 1.0, -near[j, i])
                planes[j, i, 5] = (0.0, 0.0, -1.0, far[j, i])
    return planes.reshape(ty * tx, shaders.FRUSTUM_PLANES, 4).astype(np.float32)


@dataclass(frozen=True)
class Culling:
    """The read-back culling texture: which lights reach which tile."""

    visible: np.ndarray  # (tiles, lights) bool
    columns: int

    @property
    def readback_bytes(self) -> int:
        return self.visible.shape[0] * self.columns * get_format(CULL_FORMAT).bytes_per_texel

    def lights_per_tile(self) -> np.ndarray:
        return self.visible.sum(axis=1)


BAND_PX = 32768  # pixels of one band of rows: the interpreter's arrays stay in the caches


def run_in_bands(draw: Draw, band_px: int = BAND_PX) -> DrawRun:
    """``run_draw`` of a full-target draw (no viewport, no blending or destination) evaluated
    one band of rows at a time, each band a viewport of the whole target (its pixels see the
    same uv bits: ``y0 + 0.5 + j`` is exact in float32), its outputs, fetch coordinates and a0
    indices stacked back: what one evaluation gives, without arrays of millions of pixels
    that every op streams through memory (the culling pass at thousands of lights)."""
    w, h = draw.coverage.width, draw.coverage.height
    if (draw.viewport is not None or draw.dest or any(rt.blend != "none" for rt in draw.targets)
            or not evaluation.pixels()):  # (traced only: ``run_draw`` evaluates nothing)
        return run_draw(draw)
    trace = trace_shader(draw.name, draw.shader, draw.textures, **draw.params)
    rows = max(1, band_px // max(w, 1))
    bands = [EvalBackend(draw.name, draw.textures, draw.texels, w, min(rows, h - y0), (0, y0, w, h))
             .run(draw.shader, **draw.params) for y0 in range(0, h, rows)]
    executed = executed_fetches(draw.name, trace, len(bands[0].fetch_coords))
    outs = {}
    for i, rt in enumerate(draw.targets):
        if i in bands[0].outputs:
            data = np.concatenate([np.broadcast_to(b.outputs[i], (b.height, w, b.outputs[i].shape[-1]))
                                   for b in bands])
            outs[i] = rt.format.round_trip(data[..., : rt.format.channels])
    coords = [(np.concatenate([b.fetch_coords[e][0] for b in bands]),
               np.concatenate([b.fetch_coords[e][1] for b in bands])) for e in range(len(executed))]
    a0 = {k: [np.concatenate([b.a0_indices[k][t] for b in bands]) for t in range(len(trips))]
          for k, trips in bands[0].a0_indices.items()}
    return DrawRun(draw, trace, outs, coords, programs={}, a0_indices=a0, fetch_entry_ops=executed,
                   alu_fp16=False if holds_half(trace) else None)  # evaluated at fp32


def evaluate_culling(planes: np.ndarray, sky_tiles: np.ndarray, lights_view: np.ndarray
                     ) -> tuple[EvaluatedPass | None, Culling]:
    """The C pass: ``lights_view`` (n, 4) view-space (x, y, z, radius), 4 lights per output
    texel; rows of sky tiles are not shaded (the draw covers the sky-free tiles only), and with
    no light or no sky-free tile there is no pass at all (no draw, resolve or read-back)."""
    n = len(lights_view)
    tiles = planes.shape[0]
    cols = -(-n // shaders.LIGHTS_PER_TEXEL)
    if n == 0 or tiles == 0 or sky_tiles.all():
        return None, Culling(np.zeros((tiles, n), bool), cols)
    padded = np.zeros((cols * shaders.LIGHTS_PER_TEXEL, 4), np.float32)
    padded[:n] = lights_view
    padded[n:, 3] = -1e30  # padding lights never pass
    f128 = get_format(PLANES_FORMAT)
    tex = {"lights": TextureBinding("lights", f128, cols * shaders.LIGHTS_PER_TEXEL, 1),
           "planes": TextureBinding("planes", f128, shaders.FRUSTUM_PLANES, tiles)}
    texels = {"lights": f128.round_trip(padded[None]), "planes": f128.round_trip(planes)}
    mask = np.repeat(~sky_tiles.reshape(-1)[:, None], cols, axis=1)
    draw = Draw("cull_lights", shaders.cull_lights, {}, tex, texels,
                [RenderTarget("culling", get_format(CULL_FORMAT), cols, tiles)], Coverage(cols, tiles, mask))
    run = run_in_bands(draw)
    if run.evaluated:
        out = np.where(mask[..., None], run.outputs[0], 0.0) > 0.5
        visible = out.reshape(tiles, cols * shaders.LIGHTS_PER_TEXEL)[:, :n]
    else:  # traced only: no depth range to cull by, every light reaches every sky-free tile
        visible = np.repeat(~sky_tiles.reshape(-1)[:, None], n, axis=1)
    return EvaluatedPass(draw.name, run), Culling(visible, cols)
