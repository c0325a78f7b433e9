"""The costing: a draw's or a resolve's busy clocks per unit at a fidelity level, on a machine.

``GPUS`` maps a machine's GPU name to its costing module (``xenos``, ``rsx``). Each module holds
``LEVELS``, the table of what each fidelity level asks of its units (a ``plan.LevelPlan`` per
level: raw or scheduled counts, real cache lines or rates, waterfall, simulated issue, ...),
``program`` (the scheduled shader), ``cost_draw`` and ``cost_resolve``. Adding a level is a row
in each table; adding a GPU is a module and an entry in ``GPUS``. Fetch costing that both GPUs
share is in ``fetch``; who is told of each record is in ``listen``.

Every call takes an optional ``listener`` (``listen.CostListener``): it is told every draw
(``on_draw(machine, run, cost)``, a draw of no pixel included) and every resolve
(``on_resolve(machine, cost)``) as it is costed.
"""
from __future__ import annotations

import contextlib
from dataclasses import replace
from types import ModuleType

from gpusim.cost import fetch, listen, rsx, xenos
from gpusim.cost.finish import finish
from gpusim.cost.levels import LEVELS, check_level
from gpusim.cost.plan import LevelPlan
from gpusim.draws import capabilities, evaluation
from gpusim.draws.draw import DrawRun, LineCache
from gpusim.errors import GpusimError
from gpusim.machines import Machine
from gpusim.records.draw_cost import DrawCost
from gpusim.shader import ir
from gpusim.shader.formats import Format
from gpusim.units import setup

__all__ = ["GPUS", "REAL_LINE_LEVELS", "as_costed", "cost_draw", "cost_resolve", "costing",
           "evaluates_pixels", "evaluation_for", "level_plan", "program", "program_key",
           "schedule", "texture_memory_bytes", "uses_real_lines", "with_units"]

GPUS: dict[str, ModuleType] = {"xenos": xenos, "rsx": rsx}


def costing(machine: Machine) -> ModuleType:
    """The costing module of ``machine``'s GPU."""
    try:
        return GPUS[machine.gpu]
    except KeyError:
        raise GpusimError(f"machine {machine.name}: no costing for a {machine.gpu!r} GPU "
                          f"(known: {', '.join(GPUS)})") from None


def level_plan(machine: Machine, level: str) -> LevelPlan:
    """What ``level`` asks of ``machine``'s units (its GPU's ``LEVELS`` row)."""
    check_level(level)
    mod = costing(machine)
    if level not in mod.LEVELS:
        raise GpusimError(f"machine {machine.name}: its {machine.gpu} costing has no level {level!r}")
    return mod.LEVELS[level]


def uses_real_lines(machine: Machine, level: str) -> bool:
    """Whether ``level`` costs ``machine``'s fetches from the cache lines of their coordinates."""
    return level_plan(machine, level).fetch_lines


def evaluates_pixels(level: str) -> bool:
    """Whether ``level`` reads what evaluating a draw's pixels gives on some GPU (its plan's
    ``pixels``): the levels that do not are run traced only (``evaluation_for``)."""
    check_level(level)
    return any(level in m.LEVELS and m.LEVELS[level].pixels for m in GPUS.values())


def evaluation_for(level: str) -> contextlib.AbstractContextManager:
    """The block's draws evaluated as ``level`` needs them: their pixels computed where the
    level reads them (``evaluates_pixels``), else traced only (``gpusim.draws.evaluation``).
    Where gpusim runs a technique at a level (``gpusim run``, ``sweep``, ``reproduce``,
    ``extremes``) it runs it inside this block."""
    return evaluation.evaluating(evaluates_pixels(level))


def as_costed(run: DrawRun, plan: LevelPlan) -> DrawRun:
    """``run`` as ``plan`` reads it: itself at a level that reads pixels (a traced-only run there
    is refused: its costs would be of pixels it never computed); at a level that does not, a
    view without the evaluation's fetch coordinates, branch masks and a0 indices, so that an
    evaluated run and a traced-only one of the same draw cost the same (both sides of every
    branch, each texture's footprint)."""
    if plan.pixels:
        if not run.evaluated:
            raise GpusimError(f"draw {run.draw.name}: traced without its pixels "
                              f"(gpusim.draws.evaluation) but costed at a level that reads them: "
                              f"run it under costing.evaluation_for(level)")
        return run
    if not run.evaluated:
        return run
    return replace(run, fetch_coords=[], fetch_entry_ops=(), a0_indices={}, branch_masks={},
                   fetch_coarse={}, lines=LineCache(), evaluated=False)


REAL_LINE_LEVELS = tuple(lv for lv in LEVELS
                         if all(lv in m.LEVELS and m.LEVELS[lv].fetch_lines for m in GPUS.values()))


def program_key(machine: Machine) -> tuple:
    """The key a run's scheduled program is kept under for ``machine`` (``DrawRun.programs``)."""
    return costing(machine).program_key(machine)


def program(run: DrawRun, machine: Machine):
    """The scheduled program of a run's trace on ``machine``, scheduled once per machine."""
    return costing(machine).program(run, machine)


def schedule(trace: ir.Trace, machine: Machine):
    """The machine's scheduled program for a trace (not kept anywhere)."""
    return costing(machine).scheduler.schedule(trace, machine)


def texture_memory_bytes(machine: Machine, run: DrawRun, level: str) -> int:
    """A draw's texture bytes from memory as ``level`` counts them: the distinct cache lines of
    its fetches' coordinates, dealt in the GPU costing's own lanes (scheduled levels,
    ``fetch.fetch_memory_bytes``), or the region its fetches sample (``fetch.bound_sampled_bytes``,
    the raw-count level). For techniques whose rows are byte counts. A run evaluated for other
    capabilities than ``machine``'s is refused, as by ``cost_draw``."""
    plan = level_plan(machine, level)
    capabilities.check_costed_on(machine, run)
    run = as_costed(run, plan)
    if not plan.scheduled:
        return int(fetch.bound_sampled_bytes(run))
    lanes = costing(machine).line_lanes(machine)
    costs = fetch.fetch_costs(machine, run, program(run, machine).fetch_ops, plan.fetch_lines, lanes)
    return int(fetch.fetch_memory_bytes(machine, run, costs))


def cost_draw(machine: Machine, run: DrawRun, level: str, *, listener=None) -> DrawCost:
    """The cost of a draw at ``level``; a draw that shades no pixel costs what its triangle
    setup, coarse test and ROP test spent (nothing for a quad no pixel of which is tested); a
    geometry draw's setup and coarse test are units of its record (``gpusim.units.setup``).
    The run is read as the level reads it (``as_costed``).
    A run evaluated for capabilities ``machine`` lacks or has is refused
    (``gpusim.draws.capabilities.check_costed_on``). ``listener`` is told the record."""
    plan = level_plan(machine, level)
    capabilities.check_costed_on(machine, run)
    told, run = run, as_costed(run, plan)
    if run.draw.coverage.pixels == 0:  # nothing shaded: what setup, the coarse test and ROP spent
        busy = setup.unshaded_busy(machine, run)
        counts = {"z_tested_px": run.tested_px} if busy.get("rop") else {}
        cost = finish(run.draw.name, "shader", machine, level, busy, 0, 0, counts)
    else:
        cost = costing(machine).cost_draw(machine, run, level, plan, listener)
        extra = setup.geometry_busy(machine, run)
        if extra:
            cost = with_units(cost, machine, extra)
    if run.hiz is not None or run.hiz_tiles_touched:  # the draw met a coarse (Hi-Z / Hi-stencil) test
        cost = replace(cost, counts={**cost.counts, "hiz_tiles_rejected": run.hiz_tiles_rejected,
                                     "hiz_tiles_touched": run.hiz_tiles_touched})
    listen.notify_draw(listener, machine, told, cost)
    return cost


def with_units(cost: DrawCost, machine: Machine, extra: dict[str, int]) -> DrawCost:
    """``cost`` with more units busy (a geometry draw's setup and coarse test, a rejected draw's
    coarse test): the total is the later of its total and the slowest unit; a latency
    bottleneck stays while it is longer."""
    busy = {**cost.busy_clk, **{k: cost.busy_clk.get(k, 0) + v for k, v in extra.items()}}
    top = max(busy.values())
    total = max(cost.total_clk, top)
    bottleneck = cost.bottleneck if cost.bottleneck == "latency" and total > top else \
        max(busy, key=lambda k: (busy[k], k == "texture"))
    return replace(cost, busy_clk=busy, stall_clk=total - top, total_clk=total,
                   bottleneck=bottleneck, ms=machine.clk_to_ms(total))


def cost_resolve(m: Machine, name: str, width: int, height: int, src: Format, dst: Format,
                 level: str, *, listener=None) -> DrawCost:
    """One resolve of a ``width`` x ``height`` EDRAM surface into a ``dst`` texture (Xenos; a
    GPU without EDRAM refuses it). ``listener`` is told the record."""
    plan = level_plan(m, level)
    cost = costing(m).cost_resolve(m, name, width, height, src, dst, level, plan)
    listen.notify_resolve(listener, m, cost)
    return cost
