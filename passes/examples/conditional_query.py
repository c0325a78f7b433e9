"""An occlusion query and a pass predicated on it, in a small frame (an example).

``gpusim run passes/examples/conditional_query.py --machine x360`` (or ``ps3``). The depth buffer
holds a wall at depth ``wall_depth`` with a hole of ``hole_px`` pixels (depth 1) at its centre.
A depth-only probe quad at ``probe_depth`` (depth LESS, no write, no colour) is drawn over the
middle of the screen and counts the pixels that pass (``gpusim.graph.query``); a full-screen shading
pass is predicated on that count. Behind the wall with no hole, no pixel passes and the shading
pass is left out with what it would have cost; one pixel through the hole issues it. The probe
meets the buffer's Hi-Z (the machine's tile size), so Xenos's viz query, which sees what
survives Hi-Z, tests the same tiles RSX's Z-pass report counts pixels in.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from gpusim.api import (Coarse, Coverage, DepthState, DepthStencil, Draw, EvaluatedPass, FrameGraph,
                        HiZ, PREDICATE_SIDES, RenderState, RenderTarget, d24, evaluation,
                        get_format, hiz_tile_px, run_draw, run_graph)

NAME = "conditional_query"
LDR = get_format("A8R8G8B8")


@dataclass(frozen=True)
class Params:
    width: int = field(default=64, metadata={"min": 8, "max": 1024, "doc": "frame width, px"})
    height: int = field(default=64, metadata={"min": 8, "max": 1024, "doc": "frame height, px"})
    wall_depth: float = field(default=0.5, metadata={"min": 0.0, "max": 1.0, "doc": "the wall's depth"})
    probe_depth: float = field(default=0.7, metadata={"min": 0.0, "max": 1.0, "doc": "the probe quad's depth"})
    hole_px: int = field(default=0, metadata={"min": 0, "max": 64, "doc": "edge of the square hole in the wall, px"})
    predicate_side: str = field(default="gpu", metadata={
        "choices": PREDICATE_SIDES, "doc": "who tests the predicate: the GPU, or the CPU "
        "reading the query's report back"})


def probe(sh):
    sh.export(0, sh.const((0.0, 0.0, 0.0, 1.0)))


def shade(sh):
    uv = sh.interp("uv", 2)
    sh.export(0, sh.mad(uv.xyxy, sh.const((0.5, 0.5, 0.25, 0.25)), sh.const((0.25, 0.25, 0.5, 1.0))))


def held_depth(p: Params) -> DepthStencil:
    """The wall, with its hole at the centre."""
    ds = DepthStencil.cleared(p.width, p.height, p.wall_depth)
    depth = ds.depth.copy()
    y0, x0 = (p.height - p.hole_px) // 2, (p.width - p.hole_px) // 2
    depth[y0:y0 + p.hole_px, x0:x0 + p.hole_px] = d24(np.float32(1.0))
    return DepthStencil(depth, ds.stencil)


def probe_coverage(p: Params) -> Coverage:
    """The probe quad: the middle half of the screen."""
    mask = np.zeros((p.height, p.width), bool)
    mask[p.height // 4: p.height - p.height // 4, p.width // 4: p.width - p.width // 4] = True
    return Coverage(p.width, p.height, mask)


@evaluation.cache(maxsize=16)
def evaluate(p: Params, tile: tuple[int, int], early_z: bool):
    """The probe (depth LESS against the wall's Hi-Z in ``tile`` tiles, its per-pixel test
    before the shader if ``early_z``) and the shading pass (no test: the same on every machine)."""
    held = held_depth(p)
    coarse = Coarse(z=HiZ.from_depth(held.depth, tile, "LESS"))
    state = RenderState(depth=DepthState("LESS", write=False))
    draw = Draw("probe", probe, {}, {}, {}, [RenderTarget("probe_rt", LDR, p.width, p.height, write_mask="")],
                probe_coverage(p), state=state, depth_stencil=held, quad_depth=p.probe_depth, hiz=coarse)
    lit = Draw("shade", shade, {}, {}, {}, [RenderTarget("lit", LDR, p.width, p.height)],
               Coverage(p.width, p.height))
    return EvaluatedPass("probe", run_draw(draw, early_z=early_z)), EvaluatedPass("shade", run_draw(lit))


def run(p: Params, machine, level: str, listener=None):
    """The probe counts its query; the shading pass is issued only if the query passed pixels."""
    probe_ep, shade_ep = evaluate(p, hiz_tile_px(machine), machine.early_z_per_pixel)  # per machine
    graph = FrameGraph(NAME)
    graph.gpu("probe", probe_ep, reads=("depth",), query="probe_query")
    graph.gpu("shade", shade_ep, predicate="probe_query", predicate_side=p.predicate_side)
    graph.output("lit")
    images = {"lit": shade_ep.run.outputs[0][..., :3]}  # the notes say what the query decided
    return run_graph(graph, machine, level, asdict(p), images, listener)
