"""Restore a D24S8 depth buffer into Xenos EDRAM from its resolved 32bpp depth texture
(technique ``depth_restore``), two ways:

- ``odepth``: one full-screen pass point-samples the texture and exports oDepth under depth func
  ALWAYS with depth write on and no colour written. The ROP writes every pixel's depth as it
  comes, so the Hi-Z tiles are rebuilt as depth is written (``gpusim.units.hiz`` keeps them as
  the depth is written): no extra pass. The stencil is not restored (oDepth carries depth only).
- ``aliased``: the texture bound as A8R8G8B8 and its 32-bit words written as colour (no oDepth)
  into a 32bpp render target placed on the depth buffer's EDRAM; the depth buffer then reads
  the same words back, depth and stencil alike, bit for bit. Hi-Z is not rebuilt by this pass
  (no depth goes through the ROP's Z path). A depth tile's 40-sample halves are swapped against
  a colour tile's, so the shader fetches the column-swapped texel (``depth_restore_shaders``),
  and the colour target covers the depth buffer's EDRAM pitch (whole 80-px tiles).

The depth is a built-in scene's (``gpusim.scene``, rasterized at the frame size), its stencil
the scene's material ids, packed as Xenos k_24_8 words (depth in the high 24 bits).

What limits each on Xenos comes from the shader trace and the units: one 32bpp point fetch a
pixel (texture, memory) and the write through the ROP's colour path at the rate the EDRAM
sustains (6.88 px/clk measured, xsdk M31), both ways: the Z-only double rate is the render
backend's depth-only mode, which runs no pixel shader (Xenia's ``xenos.h`` EdramMode notes; the
console's depth-only fill at 13.4-13.8 px/clk, past the shader path's 8), and an oDepth export
needs its shader. What public sources say of oDepth beyond that: writing it loses the
hierarchical-Z optimisations of the depth test (Direct3D 9 reference,
learn.microsoft.com/windows/win32/direct3dhlsl/dx9-graphics-reference-asm-ps-registers-output-depth),
i.e. no Hi-Z reject before the shader, which a depth-ALWAYS restore never has anything to
reject with: no cost here. Not modelled: whatever else the console's oDepth path costs (the
released 0.35 ms is 5.3 px/clk; shader depth reaches the EDRAM die uncompressed, which no
source rates).

Not for RSX: its depth buffer is in GDDR3 and sampled there, there is no EDRAM to restore into
(refused with one line). Published rows (withheld): ``depth_reload.<odepth|aliased>.x360.total_ms``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from gpusim.draws import evaluation
from gpusim.draws import render_state
from gpusim.technique.budget import MemoryEstimate, frame_estimate
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.graph.execute import run_graph
from gpusim.records.frame import FrameResult
from gpusim.graph.frame_graph import TARGET, FrameGraph
from gpusim.machines import Machine
from gpusim.technique.params import MAX_EDGE_PX, check_params
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.draws.render_state import DepthState, DepthStencil, RenderState
from gpusim.records.rows import Row
from gpusim.shader.formats import D24_MAX, get_format
from gpusim.shader.ir import TextureBinding
from gpusim.units.coverage import Coverage
from passes.depth_restore import shaders

NAME = "depth_restore"
METHODS = ("odepth", "aliased")
REPORT_SECTION = "passes.depth_restore.report:section"  # its section of the reproduction report
XENOS_TILE_W_PX = 80
"""Width of a Xenos EDRAM tile at 1x, 32bpp (x360.toml ``edram_tile_w_px``): the aliased
target's pitch is whole tiles, and the depth tile's halves (40 px) are what is swapped."""
D24S8, ARGB8 = get_format("D24S8"), get_format("A8R8G8B8")


@dataclass(frozen=True)
class Params:
    method: str = field(default="odepth", metadata={
        "choices": METHODS, "doc": "oDepth export of each texel, or its 32-bit word written as "
        "colour into a target aliased on the depth buffer's EDRAM"})
    width: int = field(default=1280, metadata={"min": 1, "max": MAX_EDGE_PX, "doc": "depth buffer width, px"})
    height: int = field(default=720, metadata={"min": 1, "max": MAX_EDGE_PX, "doc": "depth buffer height, px"})
    scene: str = field(default="boxes", metadata={"doc": "built-in scene name or a scene TOML file"})


ROWS: list[Row] = [Row(f"depth_reload.{m}.x360.total_ms", {"method": m}, "x360", "total_ms")
                   for m in METHODS]

PEAK_PER_PX_BYTES = 120
"""Resident bytes per pixel of a run (the scene's G-buffer, the words, texels, coordinates)."""


def peak_bytes(p: Params) -> MemoryEstimate:
    return frame_estimate(p.width, p.height, PEAK_PER_PX_BYTES)


def check(p: Params) -> None:
    """One line for a parameter outside its field's metadata (a size outside 1..MAX_EDGE_PX, an
    unknown choice): ``gpusim.technique.params.check_params``."""
    check_params(p)


def aligned_width(width: int) -> int:
    """The depth buffer's EDRAM pitch in pixels: whole tiles."""
    return -(-width // XENOS_TILE_W_PX) * XENOS_TILE_W_PX


def swapped_columns(width: int) -> np.ndarray:
    """(width,) int: the colour column on which each depth column's samples sit (an involution:
    each 40-px half of an 80-px tile swapped with the other)."""
    x = np.arange(width)
    half = XENOS_TILE_W_PX // 2
    return np.where(x % XENOS_TILE_W_PX < half, x + half, x - half)


@lru_cache(maxsize=4)
def source_words(scene: str, width: int, height: int) -> np.ndarray:
    """(H, W) uint32 k_24_8 words of the scene's depth (high 24 bits) and material (low 8)."""
    from gpusim.scene.raster import render  # deferred: numba kernels

    gb = render(scene, width, height)
    return (gb.depth_d24.astype(np.uint32) << 8) | (np.asarray(gb.material).astype(np.uint32) & 0xFF)


def word_bytes(words: np.ndarray) -> np.ndarray:
    """(H, W, 4) uint8: a 32-bit word's bytes, least significant first, as four channels."""
    return np.stack([(words >> (8 * i)) & 0xFF for i in range(4)], axis=-1).astype(np.uint8)


def bytes_word(b: np.ndarray) -> np.ndarray:
    """The inverse of ``word_bytes``."""
    b = b.astype(np.uint32)
    return b[..., 0] | (b[..., 1] << 8) | (b[..., 2] << 16) | (b[..., 3] << 24)


def _odepth_pass(words: np.ndarray) -> EvaluatedPass:
    h, w = words.shape
    depth = ((words >> 8).astype(np.float64) / D24_MAX).astype(np.float32)[..., None]
    state = RenderState(depth=DepthState("ALWAYS", write=True))
    draw = Draw("restore_odepth", shaders.odepth_restore, {},
                {"depth": TextureBinding("depth", D24S8, w, h)}, {"depth": depth}, [],
                Coverage(w, h), state=state, depth_stencil=DepthStencil.cleared(w, h))
    return EvaluatedPass("restore_odepth", run_draw(draw))


def _aliased_pass(words: np.ndarray) -> EvaluatedPass:
    h, w = words.shape
    aw = aligned_width(w)
    padded = np.zeros((h, aw), np.uint32)  # the texture bound at the buffer's pitch (whole tiles)
    padded[:, :w] = words
    texels = ARGB8.dequantize(word_bytes(padded))
    draw = Draw("restore_aliased", shaders.aliased_restore, {"width_px": aw, "tile_w_px": XENOS_TILE_W_PX},
                {"bits": TextureBinding("bits", ARGB8, aw, h)}, {"bits": texels},
                [RenderTarget("depth_alias", ARGB8, aw, h)], Coverage(aw, h))
    return EvaluatedPass("restore_aliased", run_draw(draw))


@evaluation.cache(maxsize=8)
def evaluate(p: Params):
    """(images, the restore pass, the restored k_24_8 words or None for oDepth's depth only).
    Traced only (``gpusim.draws.evaluation``: a level that reads no pixel) the scene is not
    rendered: the restore reads zero words of its size, which it does not evaluate, and there
    are no images or words."""
    check(p)
    if not evaluation.pixels():
        words = np.zeros((p.height, p.width), np.uint32)
        return {}, (_odepth_pass if p.method == "odepth" else _aliased_pass)(words), None
    words = source_words(p.scene, p.width, p.height)
    src_depth = ((words >> 8).astype(np.float64) / D24_MAX).astype(np.float32)
    if p.method == "odepth":
        ep = _odepth_pass(words)
        restored = ep.run.depth_stencil.depth
        out_words = None
    else:
        ep = _aliased_pass(words)
        held = bytes_word(ARGB8.quantize(ep.run.outputs[0]))       # the EDRAM words, colour layout
        out_words = held[:, swapped_columns(held.shape[1])][:, : p.width]  # as the depth buffer reads them
        restored = ((out_words >> 8).astype(np.float64) / D24_MAX).astype(np.float32)
    images = {"source_depth": src_depth, "restored_depth": restored}
    return images, ep, out_words


def frame_graph(p: Params, machine: Machine | None = None) -> tuple[FrameGraph, dict]:
    """The restore: one pass reading the resolved depth texture (an input) and writing the depth
    buffer in EDRAM, the frame's output (it stays in EDRAM: nothing is resolved)."""
    images, ep, _ = evaluate(p)
    graph = FrameGraph(NAME)
    graph.resource("depth_buffer", TARGET, D24S8, p.width, p.height)
    graph.gpu(ep.name, ep, reads=("depth_texture",), writes=("depth_buffer",))
    graph.output("depth_buffer")
    return graph, images


def run(p: Params, machine: Machine, level: str, listener=None) -> FrameResult:
    """Cost the restore on ``machine`` (an EDRAM machine) at ``level``."""
    check(p)
    if not machine.has_edram:
        raise GpusimError(f"depth_restore: {machine.name} renders depth into memory and samples "
                          f"it there: there is no EDRAM to restore a depth buffer into")
    graph, images = frame_graph(p, machine)
    return run_graph(graph, machine, level, asdict(p), images, listener)
