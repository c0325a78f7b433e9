"""An FXAA-style luma edge detect and blend of an aliased image, in one full-screen pass (an example).

``gpusim run passes/examples/edge_blend.py --machine ps3`` (or ``x360``). The draw is given a
second interpolant, ``posPos``, by its four corners: each pixel's top-left and bottom-right
corners in uv, as FXAA 3.11's console path precomputes them per vertex. Four bilinear fetches at
those corners each average a 2x2 of texels; their lumas' range against a threshold
(``max(threshold_min, threshold * brightest)``) is a compare, 1.0 or 0.0, and ``sh.select`` takes
the four-corner average where it is 1, the pixel elsewhere; the mask goes to alpha (an image of
``--out``). The luma work is ``half`` (``sh.fp16()``): fp16 on ps3, fp32 on x360, so the pass is
evaluated per machine.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from gpusim.api import (Coverage, Draw, EvaluatedPass, FrameGraph, RenderTarget, TextureBinding,
                        evaluation, frame_estimate, get_format, run_draw, run_graph)

NAME = "edge_blend"
LDR = get_format("A8R8G8B8")


@dataclass(frozen=True)
class Params:
    width: int = field(default=1280, metadata={"min": 2, "max": 4096, "doc": "image width, px"})
    height: int = field(default=720, metadata={"min": 2, "max": 4096, "doc": "image height, px"})
    threshold: float = field(default=0.125, metadata={  # FXAA 3.11's console defaults
        "min": 0.0, "max": 1.0, "doc": "an edge: luma range over this share of the brightest corner"})
    threshold_min: float = field(default=0.05, metadata={
        "min": 0.0, "max": 1.0, "doc": "an edge: luma range over this at least (dark areas)"})


def edge_blend(sh, threshold: float, threshold_min: float):
    pos = sh.interp("posPos", 4)                           # the second interpolant: xy, zw corners
    centre = sh.tfetch("src", sh.interp("uv", 2), filter="point")
    with sh.fp16():                                        # Cg `half`: fp16 on RSX, fp32 on Xenos
        nw, ne, sw, se = (sh.tfetch("src", c, filter="bilinear") for c in (pos.xy, pos.zy, pos.xw, pos.zw))
        w = sh.const((0.299, 0.587, 0.114))                # luma weights
        luma = sh.combine(sh.dp3(nw, w), sh.dp3(ne, w), sh.dp3(sw, w), sh.dp3(se, w))
        hi2, lo2 = sh.max(luma.xy, luma.zw), sh.min(luma.xy, luma.zw)
        hi, lo = sh.max(hi2.x, hi2.y), sh.min(lo2.x, lo2.y)  # brightest and darkest corner
        edge = sh.gt(hi - lo, sh.max(hi * threshold, threshold_min))  # 1.0 on an edge, else 0.0
        blend = (nw + ne + sw + se) * 0.25                 # a 3x3 tent around the pixel
    sh.export(0, sh.combine(sh.select(edge, blend, centre).xyz, edge))  # the mask in alpha


def aliased_image(w: int, h: int) -> np.ndarray:
    """RGBA, not antialiased: a disc, a slanted bar, a dim square (two sides under the threshold)."""
    y, x = (np.mgrid[0:h, 0:w] + 0.5) / np.array([h, w])[:, None, None]
    rgb = np.stack([0.2 + 0.3 * x, 0.25 + 0.2 * y, np.full_like(x, 0.35)], axis=-1)
    rgb[(x - 0.3) ** 2 * (w / h) ** 2 + (y - 0.5) ** 2 < 0.09] = (0.95, 0.55, 0.2)
    rgb[np.abs(y - 0.9 + 0.6 * x) < 0.02] = (0.9, 0.9, 0.95)
    rgb[(np.abs(x - 0.78) < 0.1) & (np.abs(y - 0.7) < 0.15)] = (0.3, 0.3, 0.42)
    return np.concatenate([rgb, np.ones_like(rgb[..., :1])], axis=-1)


def pos_pos(w: int, h: int) -> np.ndarray:
    """posPos at the quad's corners (TL, TR, BL, BR): uv -/+ half a texel, each pixel's corners."""
    uv, half = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), 0.5 / np.array([w, h])
    return np.concatenate([uv - half, uv + half], axis=1)


@evaluation.cache(maxsize=16)
def evaluate(p: Params, alu_fp16: bool):
    """The input and the pass, evaluated with or without fp16 ALUs (cached on the boolean)."""
    src = LDR.round_trip(aliased_image(p.width, p.height))
    draw = Draw("edge_blend", edge_blend, {"threshold": p.threshold, "threshold_min": p.threshold_min},
                {"src": TextureBinding("src", LDR, p.width, p.height)}, {"src": src},
                [RenderTarget("blended", LDR, p.width, p.height)], Coverage(p.width, p.height),
                interpolants={"posPos": pos_pos(p.width, p.height)})
    return src, EvaluatedPass("edge_blend", run_draw(draw, alu_fp16=alu_fp16))


def peak_bytes(p: Params):
    """Measured 165 MB + 276 bytes a pixel (benchmarks/bench_memory.py THIS_FILE): 350 a pixel."""
    return frame_estimate(p.width, p.height, 350)


def run(p: Params, machine, level: str, listener=None):
    """One pass reading the input, writing the frame's output."""
    src, ep = evaluate(p, machine.has_fp16_alu)          # per machine: its fp16 ALUs
    graph = FrameGraph(NAME)
    graph.gpu("edge_blend", ep, reads=("src",))
    graph.output("blended")
    out = ep.run.outputs[0]                              # RGB, and the edge mask in alpha
    images = {"input": src[..., :3], "output": out[..., :3], "edges": out[..., 3:]}
    return run_graph(graph, machine, level, asdict(p), images, listener)
