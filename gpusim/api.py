"""gpusim's public surface for technique authors: everything a technique module and a script need,
importable from here alone (``from gpusim.api import Draw, FrameGraph, run_graph, ...``).

A technique evaluates its passes once (a ``Draw`` of a shader function over a ``Coverage``, into
``RenderTarget``s, run by ``run_draw`` and kept as an ``EvaluatedPass``), declares the frame as a
``FrameGraph`` and hands it to ``run_graph`` for a ``FrameResult`` costed on a ``Machine``; its
``Params`` are parsed by ``make_params`` and its memory estimated with ``frame_estimate``; a pass
costed by its own callable (a resolve alone) returns ``PassCost``s of ``cost_draw`` and
``cost_resolve``. A draw of real triangles is a ``geometry_draw`` (``geometry_draws`` for cull
"none") of a ``Polyhedron`` (``box``, ``cuboid``, ``light_volume``) seen by a ``Camera`` or
``OrthoCamera``, run by ``run_geometry``. At a level that reads no pixel a technique's draws are
traced only (``evaluation``, set by ``evaluation_for(level)`` where gpusim runs it): a technique
that computes inputs or pictures of its own skips them where ``evaluation.pixels()`` is False,
and keeps evaluations with ``evaluation.cache``, not ``functools.lru_cache``. The
protocol it follows is ``Technique`` (``gpusim.technique.protocol``). The names behind these are
the stage packages' own (the README's package map); this module adds none.

The drivers a script calls (``predict_rows``, ``rows_frame``, ``run_sweep``, ``rank_checks``) are
imported on first use, because they bring pandas, which a technique being loaded or run does not
need.
"""
from __future__ import annotations

import importlib

from gpusim.cost.costing import cost_draw, cost_resolve, evaluation_for
from gpusim.cost.levels import LEVELS, MAIN_LEVEL
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.draws import evaluation
from gpusim.draws.draw import Draw, DrawRun, RenderTarget, run_draw
from gpusim.draws.geometry import Polyhedron, box, cuboid, light_volume
from gpusim.draws.geometry_draw import geometry_draw, geometry_draws, run_geometry
from gpusim.draws.hiz_state import Coarse, HiStencil, HiZ
from gpusim.draws.hiz_state import tile_px as hiz_tile_px
from gpusim.draws.render_state import AlphaTest, DepthState, DepthStencil, RenderState, StencilState, d24
from gpusim.errors import GpusimError
from gpusim.graph.execute import run_graph
from gpusim.graph.frame_graph import CPU_BUFFER, TARGET, TEXTURE, FrameGraph
from gpusim.graph.query import PREDICATE_SIDES
from gpusim.machines import Machine, available_machines, load_machine
from gpusim.records.frame import FrameResult, LeftOut, PassCost
from gpusim.records.rows import Row
from gpusim.scene.format import Camera
from gpusim.scene.ortho import OrthoCamera
from gpusim.shader.formats import Format, get_format
from gpusim.shader.ir import TextureBinding
from gpusim.technique.budget import MemoryEstimate, frame_estimate
from gpusim.technique.params import make_params
from gpusim.technique.protocol import Technique
from gpusim.technique.registry import get as get_technique
from gpusim.technique.registry import run_frame
from gpusim.units.coverage import Coverage

DRIVERS = {"predict_rows": "gpusim.validation.reproduce", "rows_frame": "gpusim.validation.reproduce",
           "run_sweep": "gpusim.sweep", "rank_checks": "gpusim.sweep"}
"""The drivers' names, each with the module it is imported from on first use (pandas)."""

__all__ = ["AlphaTest", "CPU_BUFFER", "Camera", "Coarse", "Coverage", "DepthState", "DepthStencil",
           "Draw", "DrawRun", "EvaluatedPass", "Format", "FrameGraph", "FrameResult", "GpusimError",
           "HiStencil", "HiZ", "LEVELS", "LeftOut", "MAIN_LEVEL", "Machine", "MemoryEstimate",
           "OrthoCamera", "PREDICATE_SIDES", "PassCost", "Polyhedron", "RenderState",
           "RenderTarget", "Row", "StencilState", "TARGET", "TEXTURE", "Technique",
           "TextureBinding", "available_machines", "box", "cost_draw", "cost_resolve", "cuboid",
           "d24", "evaluation", "evaluation_for", "frame_estimate", "geometry_draw",
           "geometry_draws", "get_format", "get_technique", "hiz_tile_px", "light_volume",
           "load_machine", "make_params", "run_draw", "run_frame", "run_geometry", "run_graph",
           *DRIVERS]


def __getattr__(name: str):
    """A driver's name (``DRIVERS``), imported when it is first asked for."""
    if name not in DRIVERS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(DRIVERS[name]), name)
    globals()[name] = value
    return value
