"""Many small draws in one pass: textured sprites, each its own draw, optionally with constants
written before it (an example).

``gpusim run passes/examples/sprite_draws.py --machine x360`` (or ``ps3``). ``sprites`` quads of
``sprite_px`` pixels on a grid, each a draw over its rectangle of a ``width`` x ``height`` screen
(``Draw(viewport=...)``) with one bilinear fetch of a small texture, blended over what the target
held, issued one after another as one pass (``FrameGraph.gpu(batched=...)``). ``constants``: each
sprite's tint is written into the pixel constants before its draw (``Draw(constant_groups=1)``).

What a draw costs beside its pixels is the console's: on x360 each draw keeps the command
processor's front end busy ``draw_front_end_clk`` and each constant group ``constant_group_clk``
(fitted on the console's 4-px cubes, xsdk M39), and the pass's draws run as a stream
(``gpusim.cost.stream``): a lone sprite waits its whole fetch latency, a stream of them pays their
front ends one after another and their latency once, pooled. Measured with gpusim 0.1.0 on
2026-12-25 (``--level vector``): with the defaults (256 sprites of 8x8 px) the front ends set the
pass on x360, 0.0302 ms (256 x 59 clk); ``--set constants=true`` 0.0517 ms (42 clk more a sprite);
``--set sprite_px=64`` 0.305 ms, set by the sprites' pixels (the ROP). RSX's per-draw cost is not
modelled: on ps3 the pass is the sum of its sprites, 0.0075 ms.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from gpusim.api import (Coverage, Draw, FrameGraph, RenderTarget, TextureBinding, evaluation,
                        frame_estimate, get_format, run_draw, run_graph)

NAME = "sprite_draws"
LDR = get_format("A8R8G8B8")
TEXTURE_PX = 16


@dataclass(frozen=True)
class Params:
    width: int = field(default=320, metadata={"min": 8, "max": 2048, "doc": "screen width, px"})
    height: int = field(default=180, metadata={"min": 8, "max": 2048, "doc": "screen height, px"})
    sprites: int = field(default=256, metadata={"min": 1, "max": 4096, "doc": "sprites, one draw each"})
    sprite_px: int = field(default=8, metadata={"min": 1, "max": 256, "doc": "a sprite's edge, px"})
    constants: bool = field(default=False, metadata={"doc": "each sprite's tint written into the "
                            "pixel constants before its draw (one constant group)"})


def peak_bytes(p: Params):
    """The screen, and each sprite's run (its outputs and fetch coordinates, some 40 bytes a
    pixel), all kept until the pass is costed."""
    return frame_estimate(p.width, p.height, 16, extra_bytes=40 * p.sprites * p.sprite_px ** 2,
                          lower=("sprites", "sprite_px", "width", "height"))


def sprite(sh, tint):
    """The sprite's texel times its tint, alpha-blended over the target."""
    sh.export(0, sh.tfetch("tex", sh.interp("uv", 2), filter="bilinear") * sh.const(tint))


@evaluation.cache(maxsize=8)
def evaluate(p: Params):
    """(the sprites' runs in issue order, the screen after them)."""
    rng = np.random.default_rng(7)
    texels = LDR.round_trip(rng.random((TEXTURE_PX, TEXTURE_PX, 4), np.float32))
    screen = np.zeros((p.height, p.width, 4), np.float32)
    per_row = max(1, p.width // p.sprite_px)
    runs = []
    for k in range(p.sprites):
        x0 = (k % per_row) * p.sprite_px % max(1, p.width - p.sprite_px + 1)
        y0 = (k // per_row) * p.sprite_px % max(1, p.height - p.sprite_px + 1)
        w, h = min(p.sprite_px, p.width - x0), min(p.sprite_px, p.height - y0)
        tint = tuple(float(c) for c in (0.5 + 0.5 * rng.random(3))) + (0.75,)
        held = screen[y0:y0 + h, x0:x0 + w].copy()
        draw = Draw("sprite", sprite, {"tint": tint}, {"tex": TextureBinding("tex", LDR, TEXTURE_PX, TEXTURE_PX)},
                    {"tex": texels}, [RenderTarget("screen", LDR, w, h, "alpha")], Coverage(w, h),
                    {0: held}, viewport=(x0, y0, p.width, p.height),
                    constant_groups=1 if p.constants else 0)
        run = run_draw(draw)
        screen[y0:y0 + h, x0:x0 + w] = run.outputs[0]
        runs.append(run)
    return tuple(runs), screen


def run(p: Params, machine, level: str, listener=None):
    """The sprites as one pass of draws into the screen target (left in EDRAM on x360)."""
    runs, screen = evaluate(p)
    graph = FrameGraph(NAME)
    graph.gpu("sprites", writes=("screen",), batched=[("sprites", r) for r in runs])
    graph.output("screen")
    return run_graph(graph, machine, level, asdict(p), {"screen": screen[..., :3]}, listener)
