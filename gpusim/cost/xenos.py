"""Xenos (Xbox 360) costing: what each fidelity level asks of its units, and how they answer.

Units: the unified shader SIMDs (``alu``: vec4 + scalar co-issued instructions per 64-pixel
vector, a0 waterfalls recirculated), the texture unit (rate by format, or cache lines per
vector), the ROP into EDRAM (``rop``, with predicated tiling), memory (texture reads under the
texture client's cap) and the resolve out of EDRAM. ``LEVELS`` is the table of what each level
asks (``gpusim.cost.plan``); the functions below read a plan, never a level's name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpusim.cost import branch as branching
from gpusim.cost import fetch, listen
from gpusim.cost.finish import finish, finish_issue
from gpusim.cost.plan import LevelPlan, raw_counts
from gpusim.draws.draw import DrawRun
from gpusim.errors import GpusimError
from gpusim.machines import Machine
from gpusim.records.draw_cost import DrawCost
from gpusim.shader import xenos as scheduler
from gpusim.shader.formats import Format
from gpusim.units import alu, issue, memory, occupancy, resolve, rop, waterfall



@dataclass(frozen=True)
class XenosPlan(LevelPlan):
    """A level's plan with what only Xenos has: ``waterfall`` (a0-relative constants that
    differ across a vector recirculate its instruction), ``client_caps`` (the texture memory
    client limited by its own cap) and ``resolve_setup`` (resolves aligned to their rectangle
    and paying their fixed cost per band)."""

    waterfall: bool
    client_caps: bool
    resolve_setup: bool

    def __post_init__(self):
        super().__post_init__()
        if self.waterfall and not self.scheduled:
            raise GpusimError("level plan: a waterfall needs the scheduled program's clauses")
        if self.waterfall and not self.pixels:
            raise GpusimError("level plan: a waterfall needs the evaluated a0 indices")


LEVELS: dict[str, XenosPlan] = {
    "roofline": XenosPlan(counts="raw", fetch_lines=False, issue="throughput", pixels=False,
                          waterfall=False, client_caps=False, resolve_setup=False),
    "analytic": XenosPlan(counts="scheduled", fetch_lines=False, issue="throughput", pixels=False,
                          waterfall=False, client_caps=True, resolve_setup=True),
    "vector": XenosPlan(counts="scheduled", fetch_lines=True, issue="throughput", pixels=True,
                        waterfall=True, client_caps=True, resolve_setup=True),
    "cycle": XenosPlan(counts="scheduled", fetch_lines=True, issue="simulated", pixels=True,
                       waterfall=True, client_caps=True, resolve_setup=True),
}

SCHEDULE_KEYS = scheduler.SCHEDULE_KEYS


def line_lanes(m: Machine) -> int:
    """The lanes one fetch's cache-line count is dealt over: a vector of ``vector_px`` pixels."""
    return int(m["vector_px"])


def program_key(m: Machine) -> tuple:
    """What the scheduled program depends on: machines that agree on these share it."""
    return ("xenos", tuple(m[k] for k in SCHEDULE_KEYS))


def program(run: DrawRun, m: Machine, key: tuple | None = None) -> scheduler.XenosProgram:
    """The run's trace scheduled for ``m``, once per ``program_key`` (shared by tile runs)."""
    key = program_key(m) if key is None else key
    if key not in run.programs:
        run.programs[key] = scheduler.schedule(run.trace, m)
    return run.programs[key]


def cost_draw(m: Machine, run: DrawRun, level: str, plan: XenosPlan, listener) -> DrawCost:
    """A shaded draw (at least one pixel) at ``level`` as ``plan`` says."""
    d = run.draw
    cov = d.coverage
    bands = rop.predicated_tiles(cov.width, cov.height, edram_surfaces(run), int(m["edram_tile_w_px"]),
                                 int(m["edram_tile_h_px"]), int(m["edram_tiles"]), d.state.msaa_samples)
    fill = rop_clk(m, run)
    caps = {"texture": m.bytes_per_clk("tex_client_cap_gbps")} if plan.client_caps else {}
    if not plan.scheduled:
        return _peak(m, run, level, fill, caps)
    key = program_key(m)
    prog = program(run, m, key)
    extra = waterfall_extra(run, prog, key) if plan.waterfall else {}
    if plan.simulated:
        return _simulated(m, run, level, plan, prog, extra, fill, caps, bands, listener)
    return _throughput(m, run, level, plan, prog, extra, fill, caps, bands)


def edram_surfaces(run: DrawRun) -> list[Format]:
    """The surfaces a draw keeps in EDRAM: every bound colour target, and the D24S8 depth
    buffer when its render state tests or writes depth or stencil."""
    formats = [t.format for t in run.draw.targets]
    if run.draw.state.uses_depth_stencil:
        formats.append(rop.DEPTH_STENCIL_FORMAT)
    return formats


def rop_clk(m: Machine, run: DrawRun) -> int:
    """ROP clocks of the draw into EDRAM: a blend reads what the target holds inside EDRAM (no
    memory traffic, no extra clocks: a 64bpp target blends at the wide rate it fills at), 4x
    MSAA colour at no extra cost, a draw writing no colour at the Z-only double rate."""
    return rop.machine_rop_clk(m, rop.rop_work(run))


def _peak(m: Machine, run: DrawRun, level: str, fill: int, caps: dict) -> DrawCost:
    """Raw trace counts at peak rates: ALU ops over every lane (two ops a lane a clock),
    fetches at the filtered rate, every bound texture's sampled region read once."""
    d = run.draw
    pixels = d.coverage.pixels
    alu_ops, fetches = raw_counts(run.trace)
    lanes = m["simd_count"] * m["simd_lanes"]
    alu_clk = math.ceil(pixels * alu_ops / (2 * lanes))
    tex_clk = math.ceil(pixels * fetches / m["tex_filtered_per_clk"])
    mem = memory.memory_clk({"texture": fetch.bound_sampled_bytes(run)}, m.bytes_per_clk("mem_gbps"), caps)
    busy = {"alu": alu_clk, "texture": tex_clk, "rop": fill, "memory": mem}
    return finish(d.name, "shader", m, level, busy, 0, pixels, {"alu_ops": alu_ops, "fetches": fetches})


def _throughput(m: Machine, run: DrawRun, level: str, plan: XenosPlan, prog, extra: dict, fill: int,
                caps: dict, bands: int) -> DrawCost:
    """Scheduled counts per shaded vector as busy clocks per unit (``extra``: the waterfall's
    recirculated issues), plus the latency the GPR-limited residency leaves uncovered."""
    cov = run.draw.coverage
    vectors = cov.vectors
    vpx = int(m["vector_px"])
    pf = facts(run, prog, program_key(m))
    clk_per = math.ceil(vpx / int(m["simd_lanes"]))
    if branching.has_branches(run):
        per_vector = branch_alu_per_vector(m, run, prog)
        alu_clk = alu.xenos_alu_clk_per_vector(per_vector, int(m["simd_count"]), int(m["simd_lanes"]), vpx)
        rounds = branching.ceil_mean(branching.clause_counts(
            run, prog.clauses, prog.trips, branching.granule_edge(m), lambda c: c.kind == "fetch"))
        chain_alu = float(np.mean(per_vector)) * clk_per
    else:
        alu_clk = alu.xenos_alu_clk(vectors, pf.alu_instructions, int(m["simd_count"]),
                                    int(m["simd_lanes"]), vpx)
        rounds = pf.fetch_rounds
        chain_alu = pf.alu_instructions * clk_per
    if extra:
        alu_clk += _waterfall_clk(m, extra)
    tex_clk, tex_bytes = fetch.texture_clk_and_bytes(m, run, prog.fetch_ops, plan.fetch_lines, vpx, vectors)
    mem = memory.memory_clk({"texture": tex_bytes}, m.bytes_per_clk("mem_gbps"), caps)
    resident = resident_vectors(m, pf, run.draw.name)
    lat = occupancy.latency_bound_clk(vectors, int(m["simd_count"]), resident, rounds,
                                      m["tex_latency_clk"], chain_alu)
    busy = {"alu": alu_clk, "texture": tex_clk, "rop": fill, "memory": mem}
    return finish(run.draw.name, "shader", m, level, busy, lat, cov.pixels,
                  _counts(pf, resident, vectors, bands))


def branch_alu_per_vector(m: Machine, run: DrawRun, prog) -> np.ndarray:
    """ALU instructions each shaded vector issues: every clause off a branch, and a branch
    side's clauses in each run where the vector runs that side (both when it diverges)."""
    counts = branching.clause_counts(run, prog.clauses, prog.trips, branching.granule_edge(m),
                                     lambda c: len(c.instrs) if c.kind == "alu" else 0)
    return np.broadcast_to(np.asarray(counts, np.int64), (run.draw.coverage.vectors,))


def resident_vectors(m: Machine, prog, name: str) -> int:
    # ``prog``: a scheduled program or its ``ProgramFacts`` (only ``gprs`` is read)
    """Vectors a SIMD holds at once under the GPR rule; a shader that needs more GPRs than the
    pixel share of the register file holds cannot run at all, which is bad input, not a cost.
    (The raw-count levels do not schedule shaders, so they never see their registers.)"""
    if prog.gprs > int(m["gpr_ps"]):
        raise GpusimError(f"draw {name}: its shader needs {prog.gprs} GPRs, more than "
                          f"gpr_ps = {int(m['gpr_ps'])} holds")
    return occupancy.resident_vectors(int(m["gpr_ps"]), prog.gprs, int(m["max_vectors_per_simd"]))


@dataclass(frozen=True)
class ProgramFacts:
    """What the costing reads of a scheduled program's counts (each a walk over its clauses),
    found once per program and kept beside it (``facts``)."""

    alu_instructions: int
    fetch_instructions: int
    coissued: int
    clause_count: int
    gprs: int
    fetch_rounds: int
    issue_clauses: int


def facts(run: DrawRun, prog, key: tuple) -> ProgramFacts:
    """``ProgramFacts`` of ``prog`` (the run's program under ``key``), kept in ``run.programs``
    beside it, so the tile runs sharing the program count it once."""
    fkey = ("facts",) + key
    got = run.programs.get(fkey)
    if got is None or got[0] is not prog:
        got = (prog, ProgramFacts(prog.alu_instructions, prog.fetch_instructions, prog.coissued,
                                  prog.clause_count, prog.gprs, prog.fetch_rounds,
                                  prog.issue_clauses))
        run.programs[fkey] = got
    return got[1]


def _counts(pf: ProgramFacts, resident: int, vectors: int, bands: int) -> dict:
    """The scheduled program's counts a draw record carries, at every scheduled level
    as its listing's header has them: ``execs`` the compiler's execs, ``clauses`` the issue units
    (runs of ALU or of fetch instructions, ``XenosProgram.issue_clauses``)."""
    return {"alu_instructions": pf.alu_instructions, "fetch_instructions": pf.fetch_instructions,
            "coissued": pf.coissued, "clauses": pf.issue_clauses, "execs": pf.clause_count,
            "gprs": pf.gprs,
            "resident_vectors": resident, "vectors": vectors, "fetch_rounds": pf.fetch_rounds,
            "edram_bands": bands}


# -- waterfall ------------------------------------------------------------------------------------

def waterfall_extra(run: DrawRun, prog, key: tuple) -> dict[tuple[int, int], np.ndarray]:
    """(clause index, run of its loop body) -> extra issues per shaded vector of that clause's
    instructions whose a0-relative constant differs across the vector's lanes, from the
    per-pixel indices the evaluated shader used (cached on the run by program key)."""
    return run.lines.waterfall_extra(key, lambda: _waterfall_extra(run, prog))


def _waterfall_extra(run: DrawRun, prog) -> dict[tuple[int, int], np.ndarray]:
    out: dict[tuple[int, int], np.ndarray] = {}
    for ci, clause in enumerate(prog.clauses):
        if clause.kind != "alu":
            continue
        for ins in clause.instrs:
            reads = [rid for o in ins.ops() for rid in o.a0_read_ids]
            if not reads:
                continue
            runs = max(len(run.a0_indices.get(r, [])) for r in reads)
            for k in range(runs):
                distinct = np.max([a0_distinct(run, r, k) for r in reads
                                   if k < len(run.a0_indices.get(r, []))], axis=0)
                extra = (distinct - 1).astype(np.int64)
                out[(ci, k)] = out[(ci, k)] + extra if (ci, k) in out else extra
    return out


def a0_distinct(run: DrawRun, read: int, k: int) -> np.ndarray:
    """Distinct registers per shaded vector of a0 read ``read`` in loop run ``k`` (kept on the
    run; a tile run of ``pipeline.split_tiles`` is given them from its parent's grid)."""
    return run.lines.a0_distinct(read, k, lambda: waterfall.distinct_per_vector(
        run.a0_indices[read][k], run.draw.coverage))


def _waterfall_clk(m: Machine, extra: dict) -> int:
    """Extra ALU clocks of the recirculated instructions, spread over the SIMDs."""
    issues = sum(int(np.sum(e)) for e in extra.values())
    clk_per = math.ceil(int(m["vector_px"]) / int(m["simd_lanes"]))
    return waterfall.recirculation_clk(issues, int(m["simd_count"]), clk_per)


# -- simulated issue ------------------------------------------------------------------------------

def _simulated(m: Machine, run: DrawRun, level: str, plan: XenosPlan, prog, extra: dict, fill: int,
               caps: dict, bands: int, listener) -> DrawCost:
    """The vectors' clauses issued event by event (``units.issue.xenos_issue``), each fetch
    clause of a loop run costed from that run's trip; ROP and memory busy as throughput, as
    floors. A listener with room gets the clause log (``listen.DrawIssue``)."""
    cov = run.draw.coverage
    vectors = cov.vectors
    vpx = int(m["vector_px"])
    simds = int(m["simd_count"])
    clk_per = math.ceil(vpx / int(m["simd_lanes"]))
    costs = fetch.fetch_costs(m, run, prog.fetch_ops, plan.fetch_lines, vpx)
    trips = [c.trip_vectors(vectors) for c in costs]
    key = program_key(m)
    cp = clause_plan(run, prog, key, frozenset(extra), tuple(len(t) for t in trips))
    first = np.cumsum([0] + [len(t) for t in trips])
    trip_ticks = issue.to_ticks(np.array([p for t in trips for p in t], np.float64).reshape(-1, vectors))
    table = np.empty((len(cp.rows), vectors), np.int64)
    alu_ticks = clk_per * issue.TICKS_PER_CLK
    edge = branching.granule_edge(m)
    for r, row in enumerate(cp.rows):
        if row.kind == 1:
            table[r] = 0
            for f, k in row.fetches:
                table[r] += trip_ticks[first[f] + k]
        else:
            table[r] = (row.issues + extra[row.extra]) * alu_ticks if row.extra is not None else \
                np.int64(row.issues * alu_ticks)
        if row.branch is not None and row.branch[0] in run.branch_masks:
            table[r] *= branching.vector_runs(run, *row.branch, edge)  # a skipped side: 0 ticks
    seq, kinds = cp.seq, cp.kinds
    pf = facts(run, prog, key)
    resident = resident_vectors(m, pf, run.draw.name)
    lat = int(issue.to_ticks(m["tex_latency_clk"]))
    issue.check_xenos_range(table, seq, vectors, lat)
    args = (seq, kinds, table, vectors, simds, resident, lat)
    room = listen.issue_room(listener)
    if room <= 0:
        end, alu_busy, tex_busy, waits = issue.xenos_issue(*args)
    else:
        log = np.empty((min(room, vectors * len(seq)), 5), np.int64)
        end, alu_busy, tex_busy, waits, n = issue.xenos_issue_log(*args, log)
        listener.on_issue(listen.DrawIssue(run.draw.name, m.name, m.clock_hz, simds, log[:n],
                                           tuple(bool(kinds[r] == 1) for r in seq), vectors * len(seq)))
    tex_bytes = fetch.fetch_memory_bytes(m, run, costs)
    mem = memory.memory_clk({"texture": tex_bytes}, m.bytes_per_clk("mem_gbps"), caps)
    busy = {"alu": issue.to_clk(alu_busy.max()), "texture": issue.to_clk(tex_busy), "rop": fill,
            "memory": mem}
    counts = {**_counts(pf, resident, vectors, bands),
              "issue_end_clk": issue.to_clk(end), "alu_idle_clk": issue.to_clk(waits)}
    return finish_issue(run.draw.name, m, busy, issue.to_clk(end), cov.pixels, counts, level)


@dataclass(frozen=True)
class PlanRow:
    """One row of the simulated clause table: a fetch clause (``kind`` 1) sums the ticks of
    ``fetches`` ((fetch op index, its trip row)); an ALU clause issues ``issues`` instructions
    plus, when ``extra`` names a waterfall key, that key's recirculations per vector."""

    kind: int
    issues: int = 0
    extra: tuple[int, int] | None = None
    fetches: tuple[tuple[int, int], ...] = ()
    branch: tuple[int, int, int] | None = None  # (branch, side, run): only its granules issue it


@dataclass(frozen=True)
class ClausePlan:
    """The clause table's shape of a program: its rows and the row each executed clause of a
    vector runs (``seq``), with each row's kind (``kinds``: 0 ALU, 1 fetch)."""

    rows: tuple[PlanRow, ...]
    seq: np.ndarray
    kinds: np.ndarray


def clause_plan(run: DrawRun, prog, key: tuple, extra_keys: frozenset, trip_rows: tuple) -> ClausePlan:
    """The ``ClausePlan`` of ``prog`` for a draw whose waterfall has ``extra_keys`` and whose
    fetch ops have ``trip_rows`` tick rows each, kept in ``run.programs`` beside the program:
    every draw of the program with the same keys and rows (tile draws) walks the loops once."""
    pkey = ("clause_plan", extra_keys, trip_rows) + key
    got = run.programs.get(pkey)
    if got is None or got[0] is not prog:
        got = (prog, _clause_plan(prog, extra_keys, trip_rows))
        run.programs[pkey] = got
    return got[1]


def _clause_plan(prog, extra_keys: frozenset, trip_rows: tuple) -> ClausePlan:
    fetch_index = {id(op): k for k, (op, _) in enumerate(prog.fetch_ops)}
    rows: dict[tuple[int, int], int] = {}
    table: list[PlanRow] = []
    seq = []
    for ci, k in issue.expand_loops(prog.clauses, prog.trips):
        clause = prog.clauses[ci]
        looped_fetch = clause.kind == "fetch" and clause.loop is not None
        looped_side = clause.branch is not None and clause.loop is not None
        row_key = (ci, k if (ci, k) in extra_keys or looped_fetch or looped_side else -1)
        br = None if clause.branch is None else (clause.branch, clause.side, k)
        if row_key not in rows:
            rows[row_key] = len(table)
            if clause.kind == "fetch":
                fetches = []
                for ins in clause.instrs:
                    f = fetch_index[id(ins.fetch.fetch)]
                    fetches.append((f, min(k, trip_rows[f] - 1)))
                table.append(PlanRow(1, fetches=tuple(fetches), branch=br))
            else:
                table.append(PlanRow(0, len(clause.instrs), (ci, k) if (ci, k) in extra_keys else None,
                                     branch=br))
        seq.append(rows[row_key])
    kinds = np.array([r.kind for r in table], np.int64)
    return ClausePlan(tuple(table), np.array(seq, np.int64), kinds)


# -- resolve --------------------------------------------------------------------------------------

def cost_resolve(m: Machine, name: str, width: int, height: int, src: Format, dst: Format,
                 level: str, plan: XenosPlan) -> DrawCost:
    """One resolve of a ``width`` x ``height`` EDRAM surface into a ``dst`` texture (one per
    predicated-tiling band when the surface does not fit in EDRAM); with ``resolve_setup``
    aligned to the resolve rectangle, its EDRAM read at the rate the EDRAM sustains
    (``edram_sustained_ratio``), paying ``resolve_fixed_clk`` per band and ``resolve_tile_clk``
    per EDRAM tile of the surface (both 0: the register's alternatives). The console's resolves
    also clear the surface as they copy; the clear is not separable from the copy. A fixed-function copy: the same
    whether the level simulates issue or not."""
    rect = int(m["resolve_rect_px"]) if plan.resolve_setup else 1
    src_b, dst_b = resolve.resolve_bytes(width, height, src, dst, rect)
    bands = rop.predicated_tiles(width, height, [src], int(m["edram_tile_w_px"]),
                                 int(m["edram_tile_h_px"]), int(m["edram_tiles"]))
    fixed, tiles = 0.0, 0
    if plan.resolve_setup:
        tiles = rop.edram_tiles(resolve.aligned(width, rect), resolve.aligned(height, rect), [src],
                                int(m["edram_tile_w_px"]), int(m["edram_tile_h_px"]))
        fixed = m["resolve_fixed_clk"] * bands + m["resolve_tile_clk"] * tiles
    bpc = m.bytes_per_clk("resolve_cap_gbps")
    clk = resolve.resolve_clk(src_b, dst_b, bpc, fixed,
                              m["edram_sustained_ratio"] if plan.resolve_setup else 1.0)
    mem = memory.memory_clk({"resolve": dst_b}, m.bytes_per_clk("mem_gbps"), {"resolve": bpc})
    busy = {"resolve": clk, "memory": mem}
    return finish(name, "resolve", m, level, busy, 0, width * height,
                  {"edram_bytes": src_b, "memory_bytes": dst_b, "edram_bands": bands,
                   "edram_tiles": tiles})
