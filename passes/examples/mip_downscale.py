"""A downscale of a zone plate through its mip chain, trilinear, in one full-screen pass (an example).

``gpusim run passes/examples/mip_downscale.py --machine x360`` (or ``ps3``). The source, a
``width`` x ``height`` zone plate (rings finer towards the edges), is bound with a full mip
chain that gpusim makes from its level 0 (``TextureBinding(..., levels=n)``, a 2x2 box a level at
8 bits) and drawn into a target ``scale`` times smaller: each output pixel steps ``scale`` source
texels, so the LOD of every 2x2 quad is log2(scale) (+ ``lod_bias``) and ``filter=trilinear``
blends the two levels around it, where the fine rings fade to grey instead of aliasing into
moire (``--set filter=bilinear`` reads the nearest level alone; ``--out`` to see both).

What trilinear costs, measured with gpusim 0.1.0 on 2026-12-24 (``--level vector``, defaults:
1280x720 to 512x288, LOD 1.32, against ``--set filter=bilinear``): on x360 the frame takes
0.116 ms against 0.101 (the pass 0.073 against 0.058, its resolve 0.043), on ps3 0.085 against
0.073. The texture unit is busy twice as long on ps3 (17,778 against 8,889 clk: half rate), 1.6x
on x360 (20,736 against 12,960 clk, where the cache lines read, not the rate's 18,432 and 9,216,
set both); but both passes are memory-bound, the second level's lines read too (x360 36,622
against 29,160 clk, ps3 42,350 against 36,610).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from gpusim.api import (Coverage, Draw, EvaluatedPass, FrameGraph, RenderTarget, TextureBinding,
                        evaluation, frame_estimate, get_format, run_draw, run_graph)

NAME = "mip_downscale"
LDR = get_format("A8R8G8B8")


@dataclass(frozen=True)
class Params:
    width: int = field(default=1280, metadata={"min": 2, "max": 4096, "doc": "source width, px"})
    height: int = field(default=720, metadata={"min": 2, "max": 4096, "doc": "source height, px"})
    scale: float = field(default=2.5, metadata={"min": 1.0, "max": 16.0, "doc": "source px per output px"})
    filter: str = field(default="trilinear", metadata={"choices": ("trilinear", "bilinear", "point"),
                                                       "doc": "the fetch's filter (on the mip chain)"})
    lod_bias: float = field(default=0.0, metadata={"min": -4.0, "max": 4.0, "doc": "added to each quad's LOD"})


def downscale(sh, filter: str, lod_bias: float):
    uv = sh.interp("uv", 2)                                # the output's screen position
    sh.export(0, sh.tfetch("src", uv, filter=filter, lod_bias=lod_bias))  # LOD from uv's steps


def zone_plate(w: int, h: int) -> np.ndarray:
    """RGBA: tinted cos(k r^2) rings, finer outwards, down to a period of 2 texels at the corners."""
    y, x = np.mgrid[0:h, 0:w] + 0.5
    r2, corner = (x - w / 2) ** 2 + (y - h / 2) ** 2, math.hypot(w, h) / 2
    ring = 0.5 + 0.5 * np.cos(np.pi * r2 / (2 * corner))   # phase slope: pi r / corner rad a px
    rgb = np.stack([ring, 0.3 + 0.5 * ring * x / w, 1.0 - 0.7 * ring], axis=-1)
    return np.concatenate([rgb, np.ones_like(rgb[..., :1])], axis=-1)


def out_size(p: Params) -> tuple[int, int]:
    return max(1, round(p.width / p.scale)), max(1, round(p.height / p.scale))


@evaluation.cache(maxsize=16)
def evaluate(p: Params):
    """The source and the pass: no half value, no depth test, so every machine's."""
    src = LDR.round_trip(zone_plate(p.width, p.height))    # level 0 at its 8-bit precision
    levels = int(math.log2(max(p.width, p.height))) + 1    # the full chain, down to 1x1
    w, h = out_size(p)
    draw = Draw("downscale", downscale, {"filter": p.filter, "lod_bias": p.lod_bias},
                {"src": TextureBinding("src", LDR, p.width, p.height, levels=levels)},
                {"src": src},                              # level 0 alone: gpusim makes the rest
                [RenderTarget("small", LDR, w, h)], Coverage(w, h))
    return src, EvaluatedPass("downscale", run_draw(draw))


def peak_bytes(p: Params):
    """Measured (benchmarks/bench_memory.py THIS_FILE, and scale=1 at 1920x1080): 154 MB + 81
    bytes a source pixel at scale 2.5, 180 at scale 1 (the output's pixels): 80 + 150/scale^2."""
    return frame_estimate(p.width, p.height, 80 + 150 / p.scale ** 2)


def run(p: Params, machine, level: str, listener=None):
    """One pass: the source (an input) sampled into the smaller target, the frame's output."""
    src, ep = evaluate(p)
    graph = FrameGraph(NAME)
    graph.gpu("downscale", ep, reads=("src",))
    graph.output("small")
    images = {"source": src[..., :3], "output": ep.run.outputs[0][..., :3]}
    return run_graph(graph, machine, level, asdict(p), images, listener)
