"""Lighting from the culling read-back: one draw per light type, tile and constant-store load.

This is the talk's "I Need a Light" loop as the CPU job issues it: for each light type present,
for each tile the culling found lights of that type in, the tile's lights are regrouped into
the pixel-shader constants, the aL loop counter is set to their number, and one additive draw
covers the tile (a 32x32 quad; the screen's edge tiles are smaller). Every draw is evaluated on
its own rectangle with the tile's own lights, so the lit image is the sum of what the draws
computed; draws of one light type and light count share their trace and scheduled program.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpusim import progress
from gpusim.draw import Draw, DrawCost, RenderTarget, cost_draw, run_draw, sum_costs
from gpusim.frame import PassCost
from gpusim.machines import Machine
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.shader.lang import trace_shader
from gpusim.units.coverage import Coverage
from passes import tiled_lighting_shaders as shaders

HDR_FORMAT = "A16B16G16R16F"


@dataclass
class TileDraw:
    kind: str
    tile: int
    run: object  # gpusim.draw.DrawRun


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
    W, H = gb.width, gb.height
    cam = gb.camera
    alb = np.concatenate([gb.albedo, np.full((H, W, 1), 0.3, np.float32)], axis=-1)
    nrm = np.concatenate([gb.normal_view * 0.5 + 0.5, np.ones((H, W, 1), np.float32)], axis=-1)
    fmt = {k: get_format(f) for k, f in (("depth", "D24S8"), ("normal", "A8R8G8B8"),
                                          ("albedo", "A8R8G8B8"))}
    tex = {k: TextureBinding(k, f, W, H) for k, f in fmt.items()}
    texels = {"depth": fmt["depth"].round_trip(gb.depth()[..., None]),
              "normal": fmt["normal"].round_trip(nrm), "albedo": fmt["albedo"].round_trip(alb)}
    tan_y = math.tan(0.5 * cam.fov_y_rad)
    return Inputs(tex, texels, W, H, cam.kZ, cam.kW, (tan_y * cam.aspect, tan_y))


def light_params(inputs: Inputs, kind: str, specular: bool, lights: list[dict], indexing: str) -> dict:
    """The light shader's parameters for one draw of ``lights`` (one constant-store load)."""
    return {"kind": kind, "specular": specular, "count": len(lights),
            "constants": shaders.light_constants(kind, lights), "kz": inputs.kz, "kw": inputs.kw,
            "tan_half": inputs.tan_half, "indexing": indexing}


def evaluate_tiles(inputs: Inputs, lights: list[dict], visible: np.ndarray, tiles_x: int, tile_px: int,
                   per_draw: dict[str, int], specular: bool, indexing: str
                   ) -> tuple[np.ndarray, list[TileDraw]]:
    """Every tile's light draws (``visible``: tiles x lights, from the culling) and the summed
    HDR image they compute."""
    W, H = inputs.width, inputs.height
    hdr = np.zeros((H, W, 3), np.float32)
    cache: dict[tuple, tuple] = {}
    draws: list[TileDraw] = []
    kinds = [lt["kind"] for lt in lights]
    for t in progress.bar(range(visible.shape[0]), desc="tile light draws", unit="tile"):
        j, i = divmod(t, tiles_x)
        x0, y0 = i * tile_px, j * tile_px
        w, h = min(tile_px, W - x0), min(tile_px, H - y0)
        if w <= 0 or h <= 0:
            continue
        for kind in shaders.LIGHT_TYPES:
            ids = [k for k in np.flatnonzero(visible[t]) if kinds[k] == kind]
            for c in range(0, len(ids), per_draw[kind]):
                chunk = [lights[k] for k in ids[c:c + per_draw[kind]]]
                sp = light_params(inputs, kind, specular, chunk, indexing)
                key = (kind, len(chunk))
                name = f"light_{kind}{'_spec' if specular else ''}"
                if key not in cache:
                    cache[key] = (trace_shader(name, shaders.light, inputs.textures, **sp), {})
                trace, programs = cache[key]
                draw = Draw(name, shaders.light, sp, inputs.textures, inputs.texels,
                            [RenderTarget("hdr", get_format(HDR_FORMAT), w, h)], Coverage(w, h),
                            viewport=(x0, y0, W, H))
                run = run_draw(draw, trace, programs)
                hdr[y0:y0 + h, x0:x0 + w] += run.outputs[0][..., :3]
                draws.append(TileDraw(kind, t, run))
    return hdr, draws


def cost_tiles(machine: Machine, draws: list[TileDraw], level: str, specular: bool,
               listener=None) -> list[PassCost]:
    """One pass per light type: its tile draws costed one by one and summed."""
    by_kind: dict[str, list[DrawCost]] = {}
    for d in draws:
        by_kind.setdefault(d.kind, []).append(cost_draw(machine, d.run, level, listener=listener))
    suffix = "_spec" if specular else ""
    return [PassCost(f"light_{kind}{suffix}",
                     (sum_costs(f"light_{kind}{suffix} x{len(costs)} draws", costs, machine, level),))
            for kind, costs in by_kind.items()]
