"""RSX (PS3) costing: what each fidelity level asks of its units, and how they answer.

Units: the quad pipes' shader units 1 and 2 (``shader_units``: passes per fragment at the
register-limited occupancy and the achieved issue efficiency), the texture unit (its issue slots
in unit 1, or the cache lines of the real coordinates), the ROP and memory (textures and render
targets live in GDDR3: a blended target is read as well as written). RSX has no EDRAM and so no
resolve. ``LEVELS`` is the table of what each level asks (``gpusim.cost.plan``); the functions
below read a plan, never a level's name.
"""
from __future__ import annotations

import math

import numpy as np

from gpusim.cost import branch as branching
from gpusim.cost import fetch
from gpusim.cost.finish import finish, finish_issue
from gpusim.cost.plan import LevelPlan, raw_counts
from gpusim.draws.draw import DrawRun
from gpusim.errors import GpusimError
from gpusim.machines import Machine
from gpusim.records.draw_cost import DrawCost
from gpusim.shader import rsx as scheduler
from gpusim.units import alu, issue, memory, rop, texture
from gpusim.units.coverage import VECTOR_EDGE_PX, Coverage

LEVELS: dict[str, LevelPlan] = {
    "roofline": LevelPlan(counts="raw", fetch_lines=False, issue="throughput", pixels=False),
    "analytic": LevelPlan(counts="scheduled", fetch_lines=False, issue="throughput", pixels=False),
    "vector": LevelPlan(counts="scheduled", fetch_lines=True, issue="throughput", pixels=True),
    "cycle": LevelPlan(counts="scheduled", fetch_lines=True, issue="simulated", pixels=True),
}

SCHEDULE_KEYS = scheduler.SCHEDULE_KEYS
LINE_LANES = VECTOR_EDGE_PX * VECTOR_EDGE_PX  # the lanes one line count covers (an 8x8 block)


def line_lanes(m: Machine) -> int:
    """The lanes one fetch's cache-line count is dealt over: an 8x8 block (``LINE_LANES``)."""
    return LINE_LANES


def program_key(m: Machine) -> tuple:
    """What the scheduled program depends on: machines that agree on these share it."""
    return ("rsx", tuple(m[k] for k in SCHEDULE_KEYS))


def program(run: DrawRun, m: Machine) -> scheduler.RsxProgram:
    """The run's trace scheduled for ``m``, once per ``program_key`` (shared by tile runs)."""
    key = program_key(m)
    if key not in run.programs:
        run.programs[key] = scheduler.schedule(run.trace, m)
    return run.programs[key]


def cost_draw(m: Machine, run: DrawRun, level: str, plan: LevelPlan, listener) -> DrawCost:
    """A shaded draw (at least one pixel) at ``level`` as ``plan`` says."""
    d = run.draw
    work = rop.rop_work(run)
    fill = rop.machine_rop_clk(m, work)
    rt_bytes = rop.target_bytes(work)
    if not plan.scheduled:
        return _peak(m, run, level, fill, rt_bytes)
    prog = program(run, m)
    # registers: the program's register space (fp16 values at fp16_register_share, each value
    # the components its write mask keeps), against the fp32 registers of full occupancy
    occ = alu.rsx_occupancy(prog.registers, m["regs_full_occupancy"])
    if plan.simulated:
        return _simulated(m, run, level, plan, prog, occ, fill, rt_bytes)
    return _throughput(m, run, level, plan, prog, occ, fill, rt_bytes)


def _peak(m: Machine, run: DrawRun, level: str, fill: int, rt_bytes: dict) -> DrawCost:
    """Raw trace counts at peak rates: ALU ops over every pipe's four lanes (two ops a lane a
    clock), fetches at the filtered rate, every bound texture's sampled region read once."""
    d = run.draw
    pixels = d.coverage.pixels
    alu_ops, fetches = raw_counts(run.trace)
    alu_clk = math.ceil(pixels * alu_ops / (2 * 4 * int(m["quad_pipes"])))
    tex_clk = math.ceil(pixels * fetches / m["tex_filtered_per_clk"])
    mem = memory.memory_clk({"texture": fetch.bound_sampled_bytes(run), **rt_bytes},
                            m.bytes_per_clk("mem_gbps"), {})
    busy = {"shader_units": alu_clk, "texture": tex_clk, "rop": fill, "memory": mem}
    return finish(d.name, "shader", m, level, busy, 0, pixels, {"alu_ops": alu_ops, "fetches": fetches})


def _wide_extra_passes(m: Machine, prog) -> float:
    """Passes per fragment a wide format's extra texture phases add (slots, not ALU work)."""
    wide, tri = m["tex_wide_rate_factor"], m["tex_trilinear_rate_factor"]
    return sum(trips * (1.0 / texture.op_rate_factor(op, wide, tri) - 1.0)
               for op, trips in prog.fetch_ops)


def _throughput(m: Machine, run: DrawRun, level: str, plan: LevelPlan, prog, occ: float, fill: int,
                rt_bytes: dict) -> DrawCost:
    """Scheduled passes per quad as shader-unit clocks; the texture unit the larger of its
    issue slots and, with real lines, each vector's lines."""
    cov = run.draw.coverage
    quads = cov.quads
    pipes = int(m["quad_pipes"])
    eff = m["fragment_issue_efficiency"]
    extra = _wide_extra_passes(m, prog)
    passes, tex_passes = _granule_passes(m, run, prog)
    shader_clk = alu.rsx_shader_clk(quads, passes + extra, pipes, occ, eff)
    tex_slot_clk = alu.rsx_shader_clk(quads, tex_passes + extra, pipes, occ, eff)
    line_clk, tex_bytes = fetch.texture_clk_and_bytes(m, run, prog.fetch_ops, plan.fetch_lines,
                                                      LINE_LANES, cov.vectors)
    mem = memory.memory_clk({"texture": tex_bytes, **rt_bytes}, m.bytes_per_clk("mem_gbps"), {})
    busy = {"shader_units": shader_clk,
            "texture": max(tex_slot_clk, line_clk if plan.fetch_lines else 0),
            "rop": fill, "memory": mem}
    return finish(run.draw.name, "shader", m, level, busy, 0, cov.pixels, _counts(prog, occ, quads))


def _granule_passes(m: Machine, run: DrawRun, prog) -> tuple[float, float]:
    """(passes, texture passes) per quad: the program's, or with dynamic branches the mean over
    the draw's quads of what each quad's granule runs (a side where any of its pixels takes it).
    Equal to the program's counts when every granule runs both sides."""
    if not branching.has_branches(run):
        return prog.cycles, prog.tex_instructions
    edge = branching.granule_edge(m)
    cov = run.draw.coverage
    quads = np.bincount(run.lines.quads(lambda: quad_blocks(cov)), minlength=cov.vectors)
    passes = branching.clause_counts(run, prog.passes, prog.trips, edge, lambda p: 1)
    tex = branching.clause_counts(run, prog.passes, prog.trips, edge, lambda p: p.tex is not None)
    return branching.quad_weighted_mean(passes, quads), branching.quad_weighted_mean(tex, quads)


def _counts(prog, occ: float, quads: int) -> dict:
    """The scheduled program's counts a draw record carries, at every scheduled level."""
    return {"passes": prog.cycles, "tex_instructions": prog.tex_instructions, "alu_ops": prog.alu_ops,
            "coissued": prog.coissued, "registers": prog.registers, "occupancy": occ, "quads": quads}


# -- simulated issue ------------------------------------------------------------------------------

def quad_blocks(cov: Coverage) -> np.ndarray:
    """The 8x8 block (index among the shaded vectors) of every shaded quad, quads block by block."""
    live = cov.blocks(VECTOR_EDGE_PX)
    index = np.full(live.shape, -1, np.int64)
    index[live] = np.arange(int(live.sum()))
    ys, xs = np.nonzero(cov.blocks(2))
    per = VECTOR_EDGE_PX // 2
    b = index[ys // per, xs // per]
    return np.ascontiguousarray(b[np.lexsort((xs, ys, b))])


def _simulated(m: Machine, run: DrawRun, level: str, plan: LevelPlan, prog, occ: float, fill: int,
               rt_bytes: dict) -> DrawCost:
    """Every quad's passes issued on its pipe (``units.issue.rsx_issue``), a fetch pass of a
    loop run costed from that run's trip; ROP and memory busy as throughput, as floors."""
    cov = run.draw.coverage
    pipes = int(m["quad_pipes"])
    eff = m["fragment_issue_efficiency"]
    wide, tri = m["tex_wide_rate_factor"], m["tex_trilinear_rate_factor"]
    costs = fetch.fetch_costs(m, run, prog.fetch_ops, plan.fetch_lines, LINE_LANES)
    vectors = cov.vectors
    # a quad's share of its pipe's texture units: 1/pipes of the units, 4 of the group's lanes;
    # one row per trip of each fetch op (one for all trips without addresses)
    first_row, per_quad = [], []
    for c in costs:
        first_row.append(len(per_quad))
        per_quad.extend(p * pipes * 4 / LINE_LANES for p in c.trip_vectors(vectors))
    rows_of = [len(c.trip_vectors(vectors)) for c in costs]
    fetch_cost = (issue.to_ticks(np.array(per_quad)).reshape(len(per_quad), vectors) if costs
                  else np.zeros((1, max(vectors, 1)), np.int64))
    fetch_index = {id(op): k for k, (op, _) in enumerate(prog.fetch_ops)}
    pass_ticks, pass_fetch = [], []
    edge = branching.granule_edge(m)
    branched = branching.has_branches(run)
    for pi, k in issue.expand_loops(prog.passes, prog.trips):
        p = prog.passes[pi]
        f = -1 if p.tex is None else fetch_index[id(p.tex.fetch)]
        slots = 1.0 if f < 0 else 1.0 / texture.op_rate_factor(prog.fetch_ops[f][0], wide, tri)
        ticks = int(issue.to_ticks(slots / eff))
        if branched and p.branch is not None and not p.control and p.branch in run.branch_masks:
            ticks = ticks * branching.vector_runs(run, p.branch, p.side, k, edge).astype(np.int64)
        pass_ticks.append(ticks)
        pass_fetch.append(-1 if f < 0 else first_row[f] + min(k, rows_of[f] - 1))
    columns = vectors if branched else 1
    pass_ticks = np.stack([np.broadcast_to(np.asarray(t, np.int64), (columns,)) for t in pass_ticks]) \
        if pass_ticks else np.zeros((0, 1), np.int64)
    inflight = issue.rsx_inflight(m["tex_latency_clk"], occ, m["quads_in_flight_per_latency_clk"])
    lat = int(issue.to_ticks(m["tex_latency_clk"]))
    end, slot, tex_slot, tex = issue.rsx_issue(
        run.lines.quads(lambda: quad_blocks(cov)), np.ascontiguousarray(pass_ticks, np.int64),
        np.asarray(pass_fetch, np.int64), np.ascontiguousarray(fetch_cost), pipes, inflight, lat)
    tex_bytes = fetch.fetch_memory_bytes(m, run, costs)
    mem = memory.memory_clk({"texture": tex_bytes, **rt_bytes}, m.bytes_per_clk("mem_gbps"), {})
    busy = {"shader_units": issue.to_clk(slot), "texture": issue.to_clk(max(tex_slot, tex)),
            "rop": fill, "memory": mem}
    counts = {**_counts(prog, occ, cov.quads), "quads_in_flight": inflight,
              "issue_end_clk": issue.to_clk(end)}
    return finish_issue(run.draw.name, m, busy, issue.to_clk(end), cov.pixels, counts, level)


def cost_resolve(m: Machine, name: str, *args, **kwargs) -> DrawCost:
    """RSX renders into memory: there is nothing to resolve."""
    raise GpusimError(f"resolve {name}: machine {m.name} (RSX) renders into memory and has no "
                      f"resolve")
