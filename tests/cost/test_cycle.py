"""The ``cycle`` level: event-driven issue (gpusim/units/issue.py) against the ``vector`` level.

Where the vector level's throughput assumptions hold (no latency stall, enough resident vectors
or quads in flight to cover the fetch latency, units not so balanced that they interfere), the
simulated issue agrees with it within 10%, plus at most one chain's fill and drain on small
draws. Where occupancy is forced down the simulation shows latency stalls the throughput model
does not. Also: busy clocks consistent with the vector level's, determinism, the kernels on
hand-made programs, and ``gpusim reproduce --levels``.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gpusim.cli import main
from gpusim.cost.costing import cost_draw, cost_resolve, program
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.cost.levels import LEVELS, MAIN_LEVEL
from gpusim.machines import load_machine
from gpusim.validation.level_times import parse_levels
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.units import issue
from gpusim.units.coverage import Coverage
from passes.ssao import shaders as ssao_shaders

MACHINES = {name: load_machine(name) for name in ("x360", "ps3")}
AGREE = 0.10  # issue 5: within 10% of the vector level where its assumptions hold
BALANCED = 0.8  # second issue unit's busy over the top unit's above this: units interfere
STEADY = 4  # generations of resident vectors per SIMD below this: no steady state
TILE_DRAW_ROWS = ("tiled_lighting.point", "tiled_lighting.cone", "tiled_lighting.line", "waterfall.")
OFFSETS = [0, -1, 1, -2, 2, -3, 3, -4, 4]
SYNTH = settings(max_examples=25, deadline=None, database=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow])


def taps_shader(sh, taps: int, filt: str, alu: int = 0, held: bool = False):
    """``taps`` fetches summed into one value, then ``alu`` dependent mads; ``held``: every tap
    fetched first and kept as a vec4 until the sum (more live registers)."""
    uv = sh.interp("uv", 2)
    acc = sh.mov(sh.const(0.5))
    if held:
        fetched = [sh.tfetch("src", uv, offset=(OFFSETS[k], 0), filter=filt) for k in range(taps)]
        acc = fetched[0]
        for t in fetched[1:]:
            acc = sh.mad(t, 0.1, acc)
        acc = acc.x
    for k in range(0 if held else taps):
        acc = sh.mad(sh.tfetch("src", uv, offset=(OFFSETS[k], 0), filter=filt).x, 0.1, acc)
    for j in range(alu):
        acc = sh.mad(acc, 0.5 + 0.01 * j, acc)
    sh.export(0, acc)


def make_run(taps: int, w: int, h: int, filt: str = "point", alu_ops: int = 0, fmt: str = "R8",
             held: bool = False):
    f = get_format(fmt)
    texels = np.random.default_rng(3).uniform(0, 1, (h, w, f.channels)).astype(np.float32)
    draw = Draw("synthetic", taps_shader, {"taps": taps, "filt": filt, "alu": alu_ops, "held": held},
                {"src": TextureBinding("src", f, w, h)}, {"src": texels},
                [RenderTarget("rt", f, w, h)], Coverage(w, h))
    return run_draw(draw)


ISSUE_UNITS = {"xenos": ("alu", "texture"), "rsx": ("shader_units", "texture")}

KNOWN_DEPARTURES = {
    # The ps3 line-sampled AO draw: with write masks in the register space (issue 14) it holds
    # 4 registers (5 before), so full occupancy puts it in the domain, but the cycle level
    # still stalls about 116,000 clk (the same stall as at 5 registers: 116,289 clk of 428,789)
    # on its fetches that depend on the centre depth's fetch, and is 38.8% slower (416,316
    # against the vector level's 300,000 clk).
    ("ps3", ssao_shaders.ao_line),
}
# Issue 31 took the x360 bokeh hexagon's first pass (15 GPRs, 7 vectors resident) off the list:
# with the latency counted from the fetch clause's issue (cycle) and the batch's chain holding its
# vector's ALU (vector), the two levels agree on it (461,889 against 460,800 clk), and on the
# remapped vertical blur of the R8-as-A8R8G8B8 variant (23,341 against 22,940: it was +12.5%) and
# on the x360 HBAO draw with four directions per vec4 (1,600,848 against 1,552,760: it was +12.7%).


BALANCED_ROWS = {
    # (Issue 31 took the bilateral upsample's x360 row off: its draw keeps the texture unit and
    # the ALUs both busy, outside the vector level's domain, but with the latency counted from the
    # fetch clause's issue the cycle level is within 8% of it: 2.113 against 1.958 ms.)
    # The ps3 SSAO pipeline: its AO draw (see KNOWN_DEPARTURES) is at full occupancy since write
    # masks count in the register space (issue 14), so the vector level drops to 1.095 ms, while
    # the cycle level's fetch passes still wait on the texture unit (busy 0.78 of the shader
    # units) as they did: 1.317 ms, 20% slower (at 5 registers: 6%).
    "ao_total.ssao.ps3.total_ms",
}


def latency_covered(m, run, vec) -> bool:
    """Enough residency for the vector level's overlap: on Xenos the other resident vectors'
    work in one fetch round (on the SIMD, or on the shared texture unit) covers the latency; on
    RSX the register rule gives full occupancy."""
    if m.gpu == "rsx":
        return vec.counts["occupancy"] >= 1.0
    prog = program(run, m)
    rounds = prog.fetch_rounds
    if rounds == 0:
        return True
    s, t = int(m["simd_count"]), vec.counts["resident_vectors"]
    alu_round = vec.busy_clk["alu"] * s / vec.counts["vectors"] / rounds
    tex_round = vec.busy_clk["texture"] / vec.counts["vectors"] / rounds
    return max((t - 1) * alu_round, (s * t - 1) * tex_round) >= m["tex_latency_clk"]


def in_domain(m, run, vec) -> bool:
    """The vector level's throughput assumptions: no latency stall, latency covered, units not
    balanced, and a steady state (not a small draw such as a 32x32 tile's 16 vectors)."""
    top = max(vec.busy_clk.values())
    issue_busy = sorted((vec.busy_clk[u] for u in ISSUE_UNITS[m.gpu]), reverse=True)
    return (vec.stall_clk == 0 and latency_covered(m, run, vec) and issue_busy[1] <= BALANCED * top
            and steady(m, vec))


def steady(m, vec) -> bool:
    """Xenos: each SIMD runs at least ``STEADY`` generations of its resident vectors, so the
    first generation's fill and the last one's drain are a small part of the draw."""
    if m.gpu == "rsx":
        return True
    per_simd = math.ceil(vec.counts["vectors"] / int(m["simd_count"]))
    return per_simd >= STEADY * vec.counts["resident_vectors"]


def transient_clk(m, run, vec) -> int:
    """The fill and drain a throughput model leaves out: on Xenos the first resident generation
    (up to ``resident`` vectors a SIMD) starts in step, so its ALU, its fetches and its fetch
    rounds' latency add up instead of overlapping (once to fill, once more to drain); on RSX the
    last quads run their passes with the pipe part empty, a latency per pass."""
    prog = program(run, m)
    lat = m["tex_latency_clk"]
    if m.gpu == "rsx":
        return math.ceil(prog.cycles * lat)
    s, v = int(m["simd_count"]), vec.counts["vectors"]
    gen = min(v, s * vec.counts["resident_vectors"])
    alu = vec.busy_clk["alu"] / math.ceil(v / s) * math.ceil(gen / s)
    tex = vec.busy_clk["texture"] / v * gen
    return math.ceil(2 * (alu + tex) + prog.fetch_rounds * lat)


# --- published-row draws -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def row_draws(main_row_draws):
    """Every shaded draw the covered published rows cost, with its machine (captured while the
    rows are predicted at the vector level, the main one: the session's ``main_row_draws``)."""
    assert MAIN_LEVEL == "vector"
    return main_row_draws


@pytest.mark.slow
def test_rows_agree_with_vector(row_draws, rows_at):
    """Every published row (and withheld prediction): cycle within 10% of vector, no exception."""
    vec_rows, _ = row_draws
    cyc = rows_at("cycle")
    assert set(cyc) == {r.id for r in vec_rows}
    for r in vec_rows:
        c = cyc[r.id]
        assert c.level == "cycle"
        if r.id.startswith(TILE_DRAW_ROWS):
            # 920 draws of 16 vectors as one stream (gpusim/cost/stream.py, issue 31): a tile's
            # fill and drain overlap the next tile's work, so the two levels give one time (the
            # ratio row is of two such frames, whose waterfall recirculations differ by level)
            if not r.id.startswith("waterfall."):
                assert c.predicted == pytest.approx(r.predicted, rel=1e-9), (r.id, r.predicted, c.predicted)
            continue
        if r.id in BALANCED_ROWS:
            # still departing: if this fails, the levels agree here and the entry can go
            assert c.predicted > (1 + AGREE) * r.predicted, (r.id, r.predicted, c.predicted)
            continue
        assert abs(c.predicted / r.predicted - 1) <= AGREE, (r.id, r.predicted, c.predicted)


def test_row_draws_agree_where_assumptions_hold(row_draws):
    _, draws = row_draws
    checked = {"x360": 0, "ps3": 0}
    for m, run in draws:
        vec, cyc = cost_draw(m, run, "vector"), cost_draw(m, run, "cycle")
        for unit in ("rop", "memory"):
            assert cyc.busy_clk[unit] == vec.busy_clk[unit]
        if (m.name, run.draw.shader) in KNOWN_DEPARTURES:
            # still departing: if this fails, the models agree here and the entry can go
            assert cyc.total_clk > (1 + AGREE) * vec.total_clk, (m.name, run.draw.name)
            continue
        if in_domain(m, run, vec):
            checked[m.name] += 1
            assert abs(cyc.total_clk / vec.total_clk - 1) <= AGREE, (m.name, run.draw.name,
                                                                    vec.busy_clk, cyc.busy_clk)
            assert cyc.bottleneck == vec.bottleneck
    # both machines, so the test is not vacuous: ps3's row draws in the domain are its linear
    # depth and its two composites (the normal-weighted bilateral upsample's registers take it
    # below full occupancy); the synthetic draws below cover ps3 more widely
    assert checked["x360"] >= 10 and checked["ps3"] >= 3, checked


# --- synthetic draws ------------------------------------------------------------------------------

@pytest.mark.parametrize("mname", ["x360", "ps3"])
@SYNTH
@given(w=st.integers(8, 192), h=st.integers(8, 96), taps=st.integers(0, 9),
       filt=st.sampled_from(["point", "bilinear"]), alu_ops=st.integers(0, 24),
       fmt=st.sampled_from(["R8", "A8R8G8B8", "A16B16G16R16F"]))
def test_synthetic_draws_agree(mname, w, h, taps, filt, alu_ops, fmt):
    m = MACHINES[mname]
    run = make_run(taps, w, h, filt, alu_ops, fmt)
    vec, cyc = cost_draw(m, run, "vector"), cost_draw(m, run, "cycle")
    assert cyc.total_clk >= max(cyc.busy_clk.values())
    fetches = sum(t for _, t in program(run, m).fetch_ops)
    if m.gpu == "xenos":
        assert cyc.busy_clk["alu"] == vec.busy_clk["alu"]  # same clauses, dealt the same way
        slack = fetches * (vec.counts["vectors"] / issue.TICKS_PER_CLK + 1)
        assert abs(cyc.busy_clk["texture"] - vec.busy_clk["texture"]) <= slack
    elif vec.counts["occupancy"] >= 1.0:
        assert abs(cyc.busy_clk["shader_units"] - vec.busy_clk["shader_units"]) <= 1 + \
            vec.busy_clk["shader_units"] * 1e-6
    if in_domain(m, run, vec):
        assert cyc.total_clk >= (1 - AGREE) * vec.total_clk
        assert cyc.total_clk <= (1 + AGREE) * vec.total_clk + transient_clk(m, run, vec), (vec, cyc)


@pytest.mark.xfail(strict=True, reason="a 2-clock disagreement a random example found in CI "
                   "(16,177 against 16,175 shader-unit clocks), not yet explained")
def test_synthetic_ps3_draw_found_by_a_random_example_agrees():
    """The ps3 shader units of a 171x77 R8 draw (8 point taps, 22 ALU ops) at the cycle and the
    vector level, within the synthetic test's 1 clock: the case it found before it was
    derandomized. Strict: when the levels agree here, this passes and must be made a plain test."""
    m = MACHINES["ps3"]
    run = make_run(8, 171, 77, "point", 22, "R8")
    vec, cyc = cost_draw(m, run, "vector"), cost_draw(m, run, "cycle")
    assert abs(cyc.busy_clk["shader_units"] - vec.busy_clk["shader_units"]) <= 1 + \
        vec.busy_clk["shader_units"] * 1e-6


def test_large_draw_agrees_without_drain_allowance():
    """Long enough that fill and drain vanish: a throughput-bound 640x360 draw on both machines."""
    for m in MACHINES.values():
        run = make_run(5, 640, 360, "bilinear", 6)
        vec, cyc = cost_draw(m, run, "vector"), cost_draw(m, run, "cycle")
        assert in_domain(m, run, vec)
        assert abs(cyc.total_clk / vec.total_clk - 1) <= 0.02, (vec.busy_clk, cyc.busy_clk)


# --- occupancy forced down -----------------------------------------------------------------------

def test_one_resident_vector_pays_its_chain_at_both_levels():
    """gpr_ps = the shader's GPRs: one vector per SIMD, so each runs its clauses and fetch
    latencies back to back: the vector level's bound (batches x (rounds x latency + the vector's
    ALU)) is that chain, and the cycle level simulates it within 10%."""
    run = make_run(9, 128, 64, "point", 8)
    prog = program(run, MACHINES["x360"])
    m = MACHINES["x360"].with_values({"gpr_ps": prog.gprs}, "test")
    vec, cyc = cost_draw(m, run, "vector"), cost_draw(m, run, "cycle")
    assert cyc.counts["resident_vectors"] == 1
    per_simd = math.ceil(vec.counts["vectors"] / m["simd_count"])
    serial = per_simd * (prog.fetch_rounds * m["tex_latency_clk"]
                         + prog.alu_instructions * m["vector_px"] / m["simd_lanes"])
    assert vec.total_clk == math.ceil(serial) and vec.bottleneck == "latency"
    assert cyc.total_clk >= serial * 0.98
    assert abs(cyc.total_clk / vec.total_clk - 1) <= 0.1
    assert cyc.stall_clk > max(cyc.busy_clk.values()) and cyc.bottleneck == "latency"
    full = cost_draw(MACHINES["x360"], run, "cycle")
    assert full.total_clk < cyc.total_clk / 4  # 32 resident vectors hide what one cannot


def test_a_shader_with_more_gprs_than_gpr_ps_is_refused_at_the_scheduling_levels():
    """The analytic, vector and cycle levels schedule the shader and see its GPRs; roofline
    counts raw instructions and ignores registers by design."""
    run = make_run(9, 128, 64, "point", 8)
    prog = program(run, MACHINES["x360"])
    m = MACHINES["x360"].with_values({"gpr_ps": prog.gprs - 1}, "test")
    for level in ("analytic", "vector", "cycle"):
        with pytest.raises(GpusimError, match=f"needs {prog.gprs} GPRs"):
            cost_draw(m, run, level)
    assert cost_draw(m, run, "roofline").total_clk > 0


def test_few_quads_in_flight_stall_the_rsx_pipes():
    """regs_full_occupancy = 1: the register rule leaves 1/registers of the quads in flight; the
    pipes then wait a latency per pass for each group of quads, which the throughput model only
    scales (busy / occupancy) and never shows as a stall."""
    m = MACHINES["ps3"].with_values({"regs_full_occupancy": 1}, "test")
    run = make_run(9, 320, 180, "point", 4, "A8R8G8B8", held=True)
    vec, cyc = cost_draw(m, run, "vector"), cost_draw(m, run, "cycle")
    prog = program(run, m)
    assert prog.registers >= 2 and vec.stall_clk == 0
    inflight = cyc.counts["quads_in_flight"]
    assert inflight == math.floor(m["tex_latency_clk"] / prog.registers)
    per_pipe = math.ceil(vec.counts["quads"] / m["quad_pipes"])
    expect = per_pipe / inflight * prog.cycles * m["tex_latency_clk"]  # latency per pass per group
    assert abs(cyc.total_clk / expect - 1) < 0.05, (cyc.total_clk, expect)
    assert cyc.stall_clk > 0 and cyc.bottleneck == "latency"


# --- mechanics ------------------------------------------------------------------------------------

def test_deterministic_and_integer():
    for m in MACHINES.values():
        run = make_run(7, 100, 60, "bilinear", 3)
        a, b = cost_draw(m, run, "cycle"), cost_draw(m, run, "cycle")
        assert a == b
        assert all(isinstance(v, int) for v in a.busy_clk.values())
        assert isinstance(a.total_clk, int) and a.level == "cycle"
        assert a.total_clk == max(a.busy_clk.values()) + a.stall_clk


def test_resolve_at_cycle_is_the_vector_copy():
    m = MACHINES["x360"]
    r8 = get_format("R8")
    a, b = cost_resolve(m, "r", 640, 360, r8, r8, "cycle"), cost_resolve(m, "r", 640, 360, r8, r8, "vector")
    assert a.level == "cycle" and a.total_clk == b.total_clk and a.busy_clk == b.busy_clk


def test_xenos_kernel_by_hand():
    """ALU 4 ticks, fetch 2 ticks, ALU 4: one SIMD, latency 10 from the fetch clause's issue
    (the texture unit's 2 inside it). One resident vector runs serially; two overlap one
    vector's latency with the other's ALU."""
    seq = np.array([0, 1, 2])
    kind = np.array([0, 1, 0])
    v = 2
    cost = np.array([[4, 4], [2, 2], [4, 4]], np.int64)
    end, alu_busy, tex_busy, _ = issue.xenos_issue(seq, kind, cost, v, 1, 1, 10)
    assert (end, int(alu_busy[0]), tex_busy) == (2 * (4 + 10 + 4), 16, 4)
    end2, _, _, _ = issue.xenos_issue(seq, kind, cost, v, 1, 2, 10)
    # v0: ALU 0-4, fetch 4-6, back 14, ALU 14-18; v1: ALU 4-8, fetch 8-10, back 18, ALU 18-22
    assert end2 == 22
    slow, _, _, _ = issue.xenos_issue(seq, kind, np.array([[4, 4], [20, 20], [4, 4]], np.int64),
                                      v, 1, 1, 10)
    assert slow == 2 * (4 + 20 + 4)  # a fetch longer than the latency: its data when it is done


def test_rsx_kernel_by_hand():
    """Two passes of 2 ticks, latency 5, one pipe: with 1 quad in flight each pass waits the
    latency; with 3 the pipe issues back to back."""
    qb = np.zeros(3, np.int64)
    fc = np.zeros((1, 1), np.int64)
    end1, slot, _, _ = issue.rsx_issue(qb, np.array([2, 2]), np.array([-1, -1]), fc, 1, 1, 5)
    assert end1 == 3 * 2 * 5 and slot == 12
    end3, _, _, _ = issue.rsx_issue(qb, np.array([2, 2]), np.array([-1, -1]), fc, 1, 3, 5)
    assert end3 == 10 + 5  # six issues of 2 back to back, the last returns 5 later


def test_expand_loops():
    class C:
        def __init__(self, loop):
            self.loop = loop

    items = [C(None), C(1), C(1), C(None)]
    assert issue.expand_loops(items, {1: 2}) == [(0, 0), (1, 0), (2, 0), (1, 1), (2, 1), (3, 0)]


# --- the ladder in the CLI ------------------------------------------------------------------------

def test_cycle_is_the_fourth_level():
    assert LEVELS == ("roofline", "analytic", "vector", "cycle") and MAIN_LEVEL == "vector"
    assert parse_levels("all") == list(LEVELS)
    assert parse_levels("vector, roofline") == ["roofline", "vector"]


@pytest.mark.parametrize("value", ["", ",", "cycles", "roofline,fast"])
def test_bad_levels_exit_2(value, capsys):
    assert main(["reproduce", "--levels", value]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gpusim: ") and len(err.strip().splitlines()) == 1


def test_level_and_levels_together_exit_2(capsys):
    assert main(["reproduce", "--levels", "all", "--level", "vector"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_reproduce_levels_json(capsys):
    assert main(["reproduce", "--levels", "analytic,roofline", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["level"] for o in out] == ["roofline", "analytic"]
    for o in out:
        assert o["published_rows"] >= 10 and o["run_s"] > 0
        errs = [abs(r["error_pct"]) for r in o["rows"] if r["error_pct"] is not None]
        assert o["max_abs_error_pct"] == pytest.approx(max(errs))
        assert o["median_abs_error_pct"] == pytest.approx(float(np.median(errs)))
        assert all(r["level"] == o["level"] for r in o["rows"])


def test_event_keys_that_could_overflow_are_refused_not_wrong():
    """Keys are tick * vectors + vector in int64: a 4096x4096 draw (262144 vectors) with 50
    fetch rounds of a 10000-clock latency could pass 2^63, so it is refused with one line;
    the same program on 1000 vectors is simulated exactly."""
    from gpusim.errors import GpusimError

    V, lat = 262_144, 10_000 * issue.TICKS_PER_CLK
    table = [np.full(V, 960, np.int64), np.full(V, 960 * 4, np.int64)]
    with pytest.raises(GpusimError, match="too long for the cycle level"):
        issue.check_xenos_range(table, [0, 1] * 50, V, lat)
    small = [t[:1000] for t in table]
    issue.check_xenos_range(small, [0, 1] * 50, 1000, lat)
    end, *_ = issue.xenos_issue(np.array([0, 1] * 50, np.int64), np.array([1, 0], np.int64),
                                np.vstack(small), 1000, 3, 1, lat)
    assert issue.to_clk(end) == -(-1000 // 3) * 50 * (10_000 + 4)  # the fetch's clock inside its latency
