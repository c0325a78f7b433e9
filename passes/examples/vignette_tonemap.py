"""A vignette and a tonemap of a procedural HDR image, in two full-screen passes (an example).

Copy this file to start your own technique: ``gpusim run vignette_tonemap.py --machine x360``.
Pass 1 darkens the fp16 HDR image towards its corners; pass 2 samples that result and maps it
to 8-bit colour (Reinhard on luminance). Because pass 2 samples pass 1's target, the frame graph
resolves it out of EDRAM on Xenos; on RSX both passes render straight into memory.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from gpusim.api import (Coverage, Draw, EvaluatedPass, FrameGraph, RenderTarget, TextureBinding,
                        evaluation, frame_estimate, get_format, run_draw, run_graph)

NAME = "vignette_tonemap"  # the name results carry (file names, JSON, sweep rows)
HDR, LDR = get_format("A16B16G16R16F"), get_format("A8R8G8B8")


@dataclass(frozen=True)  # every field has a default; --set and sweeps check min/max/choices
class Params:
    width: int = field(default=1280, metadata={"min": 1, "max": 4096, "doc": "image width, px"})
    height: int = field(default=720, metadata={"min": 1, "max": 4096, "doc": "image height, px"})
    strength: float = field(default=0.6, metadata={"min": 0.0, "max": 1.0, "doc": "corner darkening"})
    exposure: float = field(default=1.5, metadata={"min": 0.01, "max": 64.0, "doc": "exposure before the tonemap"})


# The shaders: the same code computes the pixels (on arrays) and is traced into the instructions
# that are scheduled and costed, so no instruction count is typed in by hand.
def vignette(sh, strength: float):
    uv = sh.interp("uv", 2)
    hdr = sh.tfetch("src", uv, filter="point")             # one fp16 texel per pixel
    d = uv - 0.5                                           # offset from the screen centre
    r2 = sh.mad(d.x, d.x, d.y * d.y)                       # squared distance: 0.5 at a corner
    sh.export(0, hdr * sh.sat(sh.mad(r2, -2.0 * strength, 1.0)))


def tonemap(sh, exposure: float):
    c = sh.tfetch("src", sh.interp("uv", 2), filter="point")
    lum = sh.dp3(c, sh.const((0.2126, 0.7152, 0.0722)))    # Rec. 709 luminance
    scale = sh.rcp(sh.mad(lum, exposure, 1.0)) * exposure  # Reinhard: x / (1 + x)
    sh.export(0, sh.sat(c * scale))


def hdr_image(w: int, h: int) -> np.ndarray:
    """RGBA: a sky gradient over a checker floor, and two suns far above 1 (made, not read)."""
    y, x = (np.mgrid[0:h, 0:w] + 0.5) / np.array([h, w])[:, None, None]
    sky = np.stack([0.3 + 0.4 * y, 0.5 + 0.3 * y, np.full_like(y, 1.2)], axis=-1)
    rgb = np.where(y[..., None] > 0.6, ((x * 16 // 1 + y * 16 // 1) % 2 * 0.8 + 0.1)[..., None], sky)
    for cx, cy, k in ((0.25, 0.3, 12.0), (0.7, 0.2, 6.0)):
        rgb = rgb + k * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 0.002)[..., None]
    return np.concatenate([rgb, np.ones_like(rgb[..., :1])], axis=-1)


def fullscreen(name, shader, args, src, target, fmt, p: Params) -> EvaluatedPass:
    """Draw ``shader`` over the screen, sampling the fp16 texels ``src``, into ``target``."""
    draw = Draw(name, shader, args, {"src": TextureBinding("src", HDR, p.width, p.height)},
                {"src": src}, [RenderTarget(target, fmt, p.width, p.height)], Coverage(p.width, p.height))
    # Evaluated (pixels) and traced (DAG) once, for no machine: no half value and no depth test,
    # so it is every machine's (else run_draw wants machine=: fp16 ALUs, early Z differ).
    return EvaluatedPass(name, run_draw(draw))


@evaluation.cache(maxsize=16)
def evaluate(p: Params):
    """The images and evaluated passes of ``p``: machine-independent, so cached per ``p``."""
    hdr = HDR.round_trip(hdr_image(p.width, p.height))     # the input at fp16 precision
    vig = fullscreen("vignette", vignette, {"strength": p.strength}, hdr, "vignetted", HDR, p)
    ldr = fullscreen("tonemap", tonemap, {"exposure": p.exposure}, vig.run.outputs[0], "ldr", LDR, p)
    return {"input": hdr[..., :3], "vignetted": vig.run.outputs[0][..., :3],
            "output": ldr.run.outputs[0][..., :3]}, vig, ldr  # RGB images for the PNGs


def peak_bytes(p: Params):
    """Optional: the run's peak memory from its sizes, so gpusim refuses a frame the machine
    cannot hold before computing it (measured: 164 MB + 156 bytes a pixel, so 200 a pixel)."""
    return frame_estimate(p.width, p.height, 200)  # python benchmarks/bench_memory.py THIS_FILE


def run(p: Params, machine, level: str, listener=None):
    """Declare the frame and cost it: the graph derives the resolve, the order, what is left out."""
    images, vig, ldr = evaluate(p)
    graph = FrameGraph(NAME)
    graph.gpu("vignette", vig, reads=("hdr",))       # "hdr": an input (nobody writes it)
    graph.gpu("tonemap", ldr, reads=("vignetted",))  # samples pass 1's target
    graph.output("ldr")                              # what the frame is for
    return run_graph(graph, machine, level, asdict(p), images, listener)
