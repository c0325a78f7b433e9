"""Downsample a 2x MSAA 32bpp colour target to 1x on RSX (technique ``msaa_resolve``).

RSX has no EDRAM: the 2x target is in GDDR3, stored as a surface twice as wide with each pixel's
two samples side by side (``msaa_resolve_shaders``: RPCS3's reading of
CELL_GCM_SURFACE_DIAGONAL_CENTERED_2). One full-screen pass over the 1x target samples that
surface as an A8R8G8B8 texture of twice the width with one bilinear fetch midway between the two
samples, which weights them half and half, and writes their average. What limits it comes from
the trace and the units: the fetch of the 2x surface (its bytes through the texture cache from
GDDR3) and the write of the 1x target, sharing GDDR3.

The samples are a seeded image of 8-bit values (every channel, uniform), so the average meets
every rounding case; the result equals the float64 average rounded to unorm8 (``reference``).

Not for Xenos: there a 2x target lives in EDRAM and its resolve averages the samples as it copies
them out (the resolve does it, no shader pass); ``gpusim.cost.costing.cost_resolve`` takes no sample
count, so that is refused with one line rather than costed as a 1x resolve.
Published row (withheld): ``msaa_resolve.2x_to_1x.ps3.total_ms``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from gpusim.draws import evaluation
from gpusim.technique.budget import MemoryEstimate, frame_estimate
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.graph.execute import run_graph
from gpusim.records.frame import FrameResult
from gpusim.graph.frame_graph import FrameGraph
from gpusim.machines import Machine
from gpusim.technique.params import MAX_EDGE_PX, check_params
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.records.rows import Row
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.units.coverage import Coverage
from passes.msaa_resolve import shaders

NAME = "msaa_resolve"
REPORT_SECTION = "passes.depth_restore.report:msaa_section"  # its section of the reproduction report
SAMPLES = 2
ARGB8 = get_format("A8R8G8B8")


@dataclass(frozen=True)
class Params:
    width: int = field(default=1280, metadata={"min": 1, "max": MAX_EDGE_PX, "doc": "1x target width, px"})
    height: int = field(default=720, metadata={"min": 1, "max": MAX_EDGE_PX, "doc": "1x target height, px"})
    seed: int = field(default=1, metadata={"min": 0, "doc": "seed of the samples' values"})


ROWS: list[Row] = [Row("msaa_resolve.2x_to_1x.ps3.total_ms", {}, "ps3", "total_ms")]

PEAK_PER_PX_BYTES = 100
"""Resident bytes per 1x pixel of a run (the samples, texels, coordinates, the result)."""


def peak_bytes(p: Params) -> MemoryEstimate:
    return frame_estimate(p.width, p.height, PEAK_PER_PX_BYTES)


def check(p: Params) -> None:
    """One line for a parameter outside its field's metadata (a size outside 1..MAX_EDGE_PX, an
    unknown choice): ``gpusim.technique.params.check_params``."""
    check_params(p)


def samples_surface(width: int, height: int, seed: int) -> np.ndarray:
    """(H, 2W, 4) uint8: the 2x surface as RSX stores it, pixel x's samples at 2x and 2x + 1."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (height, SAMPLES * width, 4), dtype=np.uint8)


def reference(surface: np.ndarray) -> np.ndarray:
    """(H, W, 4) float64: each pixel's two samples averaged in float64 (before any rounding)."""
    s = surface.astype(np.float64) / 255.0
    return 0.5 * (s[:, 0::2] + s[:, 1::2])


@evaluation.cache(maxsize=8)
def evaluate(p: Params):
    """(images, the downsample pass). Traced only (a level that reads no pixel) the samples
    are zero and unmade, and there are no images."""
    check(p)
    sw = SAMPLES * p.width
    if evaluation.pixels():
        texels = ARGB8.dequantize(samples_surface(p.width, p.height, p.seed))
    else:
        texels = np.zeros((p.height, sw, 4), np.float32)
    draw = Draw("downsample_2x", shaders.average_2x, {},
                {"samples": TextureBinding("samples", ARGB8, sw, p.height)}, {"samples": texels},
                [RenderTarget("resolved", ARGB8, p.width, p.height)], Coverage(p.width, p.height))
    ep = EvaluatedPass("downsample_2x", run_draw(draw))
    if not evaluation.pictures():
        return {}, ep
    return {"samples": texels[..., :3], "resolved": ep.run.outputs[0][..., :3]}, ep


def frame_graph(p: Params, machine: Machine | None = None) -> tuple[FrameGraph, dict]:
    """One pass: the 2x surface (an input of the frame) sampled, the 1x target written and asked
    for as a texture (on RSX it is rendered in memory: nothing to resolve)."""
    images, ep = evaluate(p)
    graph = FrameGraph(NAME)
    graph.gpu(ep.name, ep, reads=("msaa_2x",))
    graph.output("resolved")
    return graph, images


def run(p: Params, machine: Machine, level: str, listener=None) -> FrameResult:
    """Cost the downsample on ``machine`` (one that renders into memory) at ``level``."""
    check(p)
    if machine.has_edram:
        raise GpusimError(f"msaa_resolve: on {machine.name} a 2x target in EDRAM is averaged by its "
                          f"resolve, not by a shader pass; resolves of MSAA sources are not modelled")
    graph, images = frame_graph(p, machine)
    return run_graph(graph, machine, level, asdict(p), images, listener)
