"""The Xenon side of tiled deferred shading: the CPU jobs' durations and the frame's timeline.

Two CPU jobs run between the GPU passes (the talk's Timeline slide): building the tiles' mini-
frusta from the read-back classification, and parsing the read-back culling texture into the
lighting draws (per light type, tile and material permutation: light constants, the aL loop
counter, one draw). Their durations are counts from the real classification and culling results
times per-item CPU costs that are model choices [D]: no public figure gives Xenon job timings, so
they are round numbers of the right order for an in-order 3.2 GHz core (a few hundred clocks per
tile frustum, tens per culling texel, a few hundred per draw call), to vary, not to trust.

Light constants reach the GPU either through constant-buffer pointers (written once per light,
one pointer per draw) or by SetPixelShaderConstant copies (every draw copies its lights' float4s
into the command buffer); the parse job's duration shows the difference.
"""
from __future__ import annotations

from dataclasses import dataclass

from gpusim.errors import GpusimError
from gpusim.timeline import KICKS, DemoParams, Schedule, tiled_deferred_demo

CONSTANT_PATHS = ("pointer", "copy")

FRUSTUM_CLK_PER_TILE = 300
"""[D] Xenon clocks to turn one tile's depth range and rectangle into 6 planes (two D24 -> view
depth divides, four plane normalisations, the stores)."""
READ_CLK_PER_TEXEL = 10
"""[D] Xenon clocks to read and test one read-back texel (uncached, write-combined memory)."""
REGROUP_CLK_PER_LIGHT = 40
"""[D] Xenon clocks to append one visible light of a tile to that tile's list."""
DRAW_CLK = 400
"""[D] Xenon clocks to emit one lighting draw: shader, loop counter (SetPixelShaderConstantI),
the draw packet."""
POINTER_CLK = 40
"""[D] Xenon clocks to set one constant-buffer pointer for a draw."""
COPY_CLK_PER_FLOAT4 = 24
"""[D] Xenon clocks to copy one float4 constant into the command buffer."""


@dataclass(frozen=True)
class CpuJobs:
    """The two jobs' Xenon clocks and the counts they come from."""

    frustum_clk: int
    parse_clk: int
    draws: int
    tile_lists: int  # (tile, light type) pairs that get draws
    light_refs: int


def cpu_jobs(tiles: int, sky_free_tiles: int, cull_texels: int, lists: list[tuple[int, int, int]],
             light_consts: int, constants: str) -> CpuJobs:
    """Job durations from the frame's counts. ``lists`` holds one (light count, lights per draw,
    float4 constants per light) per tile and light type that gets draws (one draw, more where
    the constant store spills); ``light_consts`` is the float4 count of every light once."""
    if constants not in CONSTANT_PATHS:
        raise GpusimError(f"unknown constant path {constants!r} (known: {', '.join(CONSTANT_PATHS)})")
    frustum = tiles * READ_CLK_PER_TEXEL + sky_free_tiles * FRUSTUM_CLK_PER_TILE
    draws = sum(-(-n // per) for n, per, _ in lists if n > 0)
    refs = sum(n for n, _, _ in lists)
    parse = cull_texels * READ_CLK_PER_TEXEL + refs * REGROUP_CLK_PER_LIGHT + draws * DRAW_CLK
    if constants == "pointer":
        parse += light_consts * COPY_CLK_PER_FLOAT4 + draws * POINTER_CLK
    else:
        parse += sum(n * c for n, _, c in lists) * COPY_CLK_PER_FLOAT4
    return CpuJobs(frustum, parse, draws, len({i for i, (n, _, _) in enumerate(lists) if n > 0}), refs)


def frame_timelines(ds_clk: int, cull_clk: int, light_clk: int, classification_bytes: int,
                    culling_bytes: int, jobs: CpuJobs) -> dict[str, Schedule]:
    """The frame's timeline with each kick of the CPU jobs: a MEMEXPORT token written as the
    last GPU work of DS and of C, or a callback after them."""
    p = DemoParams(ds_clk=max(ds_clk, 1), ds_export_at_clk=max(ds_clk, 1),
                   cull_clk=max(cull_clk, 1), cull_export_at_clk=max(cull_clk, 1),
                   light_clk=light_clk, frustum_cpu_clk=jobs.frustum_clk,
                   parse_cpu_clk=jobs.parse_clk, classification_bytes=classification_bytes,
                   culling_bytes=culling_bytes)
    return {kick: tiled_deferred_demo(kick, p).run() for kick in KICKS}
