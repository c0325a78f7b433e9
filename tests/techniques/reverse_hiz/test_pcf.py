"""Shadow-map compare and PCF (``sh.shadow_pcf``): the evaluated filter against a float64
brute-force of the kernel, and what each GPU's lowering makes of the one call.

The kernel (the same for the reverse_hiz reference): a W x H map of stored D24 depths, texel
(i, j) centred at ((i + 0.5) / W, (j + 0.5) / H), clamp-to-edge; for a receiver at (u, v) with
depth ``ref``: x = u W - 0.5, i0 = floor(x), fx = x - i0 (y likewise), the fractions rounded to
``BILINEAR_WEIGHT_BITS`` (8) bits; lit(i, j) = 1 when min(ref, 1) <= stored(i, j) (float32
values: the stored one as a fetch reads it, code / (2^24 - 1)); the result is the bilinear mix
of the four lit values. Weights of k / 256 and lit values of 0 or 1 make every float32 sum and
product exact, so the evaluation must equal the brute-force exactly (tolerance 0).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gpusim.cost.costing import cost_draw, evaluates_pixels, uses_real_lines
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.cost.levels import LEVELS
from gpusim.shader import rsx, xenos
from gpusim.shader.formats import get_format
from gpusim.shader.ir import GET_WEIGHTS, TextureBinding
from gpusim.shader.lang import eval_shader, trace_shader
from gpusim.shader.sample import BILINEAR_WEIGHT_BITS
from gpusim.units.coverage import Coverage

D24, R32F, RG32F = get_format("D24S8"), get_format("R32F"), get_format("G32R32F")
MAP_W, MAP_H = 37, 23  # odd sizes: no texel centre falls on a power-of-two fraction by chance
PX_W, PX_H = 48, 40


def brute_pcf(stored: np.ndarray, u: np.ndarray, v: np.ndarray, ref: np.ndarray,
              offset=(0.0, 0.0)) -> np.ndarray:
    """The kernel of the module docstring, one receiver at a time, in float64."""
    h, w = stored.shape
    scale = float(1 << BILINEAR_WEIGHT_BITS)
    out = np.empty(u.shape, np.float64)
    for k in np.ndindex(u.shape):
        x = float(u[k]) * w + offset[0] - 0.5
        y = float(v[k]) * h + offset[1] - 0.5
        i0, j0 = math.floor(x), math.floor(y)
        fx = round((x - i0) * scale) / scale
        fy = round((y - j0) * scale) / scale
        r = min(float(np.float32(ref[k])), 1.0)

        def lit(i, j):
            return 1.0 if r <= float(stored[min(max(j, 0), h - 1), min(max(i, 0), w - 1)]) else 0.0

        out[k] = ((1 - fx) * (1 - fy) * lit(i0, j0) + fx * (1 - fy) * lit(i0 + 1, j0)
                  + (1 - fx) * fy * lit(i0, j0 + 1) + fx * fy * lit(i0 + 1, j0 + 1))
    return out


def _pcf_shader(sh, offsets=((0.0, 0.0),)):
    """Receivers read from textures (one texel per pixel): their map coordinate and depth."""
    uv = sh.interp("uv", 2)
    coord = sh.tfetch("coords", uv)
    ref = sh.tfetch("refs", uv)
    acc = None
    for off in offsets:
        got = sh.shadow_pcf("shadow", coord, ref, offset=off)
        acc = got if acc is None else acc + got
    sh.export(0, acc if len(offsets) == 1 else acc * (1.0 / len(offsets)))


def _bindings():
    return {"shadow": TextureBinding("shadow", D24, MAP_W, MAP_H),
            "coords": TextureBinding("coords", RG32F, PX_W, PX_H),
            "refs": TextureBinding("refs", R32F, PX_W, PX_H)}


def _receivers(seed: int, stored: np.ndarray):
    """Random receivers over and past the map's edges; a third of them at a stored depth."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-0.15, 1.15, (PX_H, PX_W, 2)).astype(np.float32)
    ref = rng.uniform(-0.05, 1.05, (PX_H, PX_W)).astype(np.float32)
    pick = rng.random((PX_H, PX_W)) < 1 / 3
    ii = rng.integers(0, MAP_W, (PX_H, PX_W))
    jj = rng.integers(0, MAP_H, (PX_H, PX_W))
    ref = np.where(pick, stored[jj, ii], ref).astype(np.float32)
    return uv, ref


def _evaluate(stored, uv, ref, offsets=((0.0, 0.0),), alu_fp16=False):
    texels = {"shadow": stored[..., None], "coords": uv, "refs": ref[..., None]}
    sh = eval_shader("pcf", _pcf_shader, _bindings(), texels, PX_W, PX_H, alu_fp16=alu_fp16,
                     offsets=offsets)
    return sh.outputs[0][..., 0]


def _d24(values) -> np.ndarray:
    return D24.round_trip(np.asarray(values, np.float32))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pcf_equals_the_brute_force_kernel_exactly(seed):
    rng = np.random.default_rng(100 + seed)
    stored = _d24(rng.random((MAP_H, MAP_W)))
    uv, ref = _receivers(seed, stored)
    got = _evaluate(stored, uv, ref)
    want = brute_pcf(stored, uv[..., 0], uv[..., 1], ref)
    assert np.array_equal(got.astype(np.float64), want)
    assert 0.0 < got.mean() < 1.0 and len(np.unique(got)) > 10  # a real mix, not all 0 or 1


def test_pcf_at_the_fp16_machine_is_the_same():
    """The compare and the mix are not ``half`` values: RSX's fp16 ALUs change nothing."""
    rng = np.random.default_rng(7)
    stored = _d24(rng.random((MAP_H, MAP_W)))
    uv, ref = _receivers(7, stored)
    assert np.array_equal(_evaluate(stored, uv, ref), _evaluate(stored, uv, ref, alu_fp16=True))


def test_receiver_at_the_stored_depth_is_lit():
    """LESS_EQUAL: a receiver exactly at the occluder's stored depth is lit, at texel centres
    (one texel weighted) and between texels of one depth."""
    rng = np.random.default_rng(3)
    stored = _d24(rng.random((MAP_H, MAP_W)))
    i = rng.integers(0, MAP_W, (PX_H, PX_W))
    j = rng.integers(0, MAP_H, (PX_H, PX_W))
    uv = np.stack([(i + 0.5) / MAP_W, (j + 0.5) / MAP_H], axis=-1).astype(np.float32)
    ref = stored[j, i]
    assert np.all(_evaluate(stored, uv, ref) == 1.0)
    flat = np.full((MAP_H, MAP_W), _d24(0.6180339)[()], np.float32)
    uv2, _ = _receivers(4, flat)
    assert np.all(_evaluate(flat, uv2, np.full((PX_H, PX_W), flat[0, 0], np.float32)) == 1.0)
    just_behind = np.nextafter(flat[0, 0], np.float32(2.0))
    assert np.all(_evaluate(flat, uv2, np.full((PX_H, PX_W), just_behind, np.float32)) == 0.0)


def test_reference_beyond_far_is_clamped_to_the_far_plane():
    """A reference past 1 compares as 1: lit where the map holds the far plane (cleared, no
    occluder), shadowed wherever anything was drawn."""
    uv, _ = _receivers(5, np.ones((MAP_H, MAP_W), np.float32))
    beyond = np.full((PX_H, PX_W), 1.5, np.float32)
    assert np.all(_evaluate(np.ones((MAP_H, MAP_W), np.float32), uv, beyond) == 1.0)
    near_far = np.full((MAP_H, MAP_W), _d24(0.9999)[()], np.float32)
    assert np.all(_evaluate(near_far, uv, beyond) == 0.0)
    assert np.all(_evaluate(near_far, uv, np.full((PX_H, PX_W), np.inf, np.float32)) == 0.0)


def test_receivers_past_the_edges_read_the_edge_texels():
    """Clamp-to-edge: far outside the map the filter reads the edge texel alone."""
    stored = np.zeros((MAP_H, MAP_W), np.float32)
    stored[:, 0] = 1.0  # lit only by the left column
    uv = np.zeros((PX_H, PX_W, 2), np.float32)
    uv[..., 0] = -3.0
    uv[..., 1] = np.linspace(-2, 3, PX_W, dtype=np.float32)[None, :]
    ref = np.full((PX_H, PX_W), 0.5, np.float32)
    assert np.all(_evaluate(stored, uv, ref) == 1.0)
    uv[..., 0] = 4.0
    assert np.all(_evaluate(stored, uv, ref) == 0.0)


def test_four_offset_taps_are_the_3x3_tent():
    """A larger kernel is a sum of calls: 4 taps at +-0.5 texel, each the 2x2 PCF there."""
    rng = np.random.default_rng(11)
    stored = _d24(rng.random((MAP_H, MAP_W)))
    uv, ref = _receivers(11, stored)
    offs = ((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5))
    got = _evaluate(stored, uv, ref, offsets=offs)
    want = sum(brute_pcf(stored, uv[..., 0], uv[..., 1], ref, o) for o in offs) * 0.25
    assert np.array_equal(got.astype(np.float64), want)


def _counts(trace, x360, ps3):
    xp, rp = xenos.schedule(trace, x360), rsx.schedule(trace, ps3)
    x_kinds = [ins.fetch.fetch.opcode for c in xp.clauses if c.kind == "fetch" for ins in c.instrs]
    return xp, rp, x_kinds


def test_each_gpu_lowers_the_call_to_what_it_has(x360, ps3):
    """RSX: one compare fetch; Xenos: getWeights2D and 4 point fetches, and the compares and
    lerps on the ALU, so more fetches and more ALU work for the same shader."""
    tr = trace_shader("pcf", _pcf_shader, _bindings())
    xp, rp, kinds = _counts(tr, x360, ps3)
    assert len(tr.fetches()) == 3  # two receiver reads and one compare fetch
    assert len(rp.fetch_ops) == 3
    assert xp.fetch_instructions == 2 + 5
    assert sorted(kinds).count(GET_WEIGHTS) == 1 and kinds.count("tfetch") == 6
    pcf_fetches = [op for op, _ in xp.fetch_ops if op.texture.name == "shadow"]
    assert {op.offset_texels for op in pcf_fetches if op.opcode == "tfetch"} == {
        (-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)}
    assert "sge" in xp.listing() and "getWeights2D" in xp.listing()
    assert "shadow:D24S8 bilinear" in rp.listing()
    assert rp.tex_instructions == 3
    assert xp.vector_ops + xp.scalar_ops > rp.alu_ops
    assert xp.vector_ops + xp.scalar_ops >= 6  # min, sge, two lerps of add + mad


def test_a_tent_of_four_taps_costs_four_of_each(x360, ps3):
    """Offsets of +-0.5 and +-1 texel are in Xenos's fetch words; RSX adds them on its ALU."""
    one = trace_shader("pcf", _pcf_shader, _bindings())
    four = trace_shader("pcf4", _pcf_shader, _bindings(),
                        offsets=((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)))
    x1, r1, _ = _counts(one, x360, ps3)
    x4, r4, _ = _counts(four, x360, ps3)
    assert x4.fetch_instructions - 2 == 4 * (x1.fetch_instructions - 2)
    assert len(r4.fetch_ops) - 2 == 4 * (len(r1.fetch_ops) - 2)
    assert r4.tex_instructions - 2 == 4 * (r1.tex_instructions - 2)
    assert r4.alu_ops > r1.alu_ops  # the coordinate adds


def test_an_offset_xenos_cannot_encode_is_one_add(x360):
    base = trace_shader("pcf", _pcf_shader, _bindings())
    far = trace_shader("pcf_far", _pcf_shader, _bindings(), offsets=((9.0, 0.0),))
    xb, xf = xenos.schedule(base, x360), xenos.schedule(far, x360)
    assert xf.fetch_instructions == xb.fetch_instructions
    assert "c(offset 9,0)" in xf.listing()


def test_shadow_pcf_refuses_what_it_cannot_compare():
    def on_colour(sh):
        sh.export(0, sh.shadow_pcf("coords", sh.interp("uv", 2), 0.5))

    def wide_ref(sh):
        uv = sh.interp("uv", 2)
        sh.export(0, sh.shadow_pcf("shadow", uv, uv))

    with pytest.raises(GpusimError, match="D24S8"):
        trace_shader("bad", on_colour, _bindings())
    with pytest.raises(GpusimError, match="1-component"):
        trace_shader("bad", wide_ref, _bindings())


def _map_shader(sh, compare: bool):
    uv = sh.interp("uv", 2)
    if compare:
        sh.export(0, sh.shadow_pcf("shadow", uv, sh.mad(uv.x, 0.5, 0.25)))
    else:
        sh.export(0, sh.tfetch("shadow", uv, filter="bilinear"))


def _map_run(compare: bool):
    rng = np.random.default_rng(21)
    w, h = 64, 32
    tex = {"shadow": TextureBinding("shadow", D24, 2 * w, 2 * h)}
    d = Draw("pcf" if compare else "plain", _map_shader, {"compare": compare}, tex,
             {"shadow": _d24(rng.random((2 * h, 2 * w, 1)))},
             [RenderTarget("mask", get_format("R8"), w, h)], Coverage(w, h))
    return run_draw(d)


def test_a_costed_pcf_draw_on_each_gpu(x360, ps3):
    """RSX's compare fetch costs the texture unit what a bilinear fetch of the map does; Xenos's
    five fetch instructions cost it five times the rate at every scheduled level (with real
    lines at least that: each point tap costs its own lines, the getWeights2D none). The
    roofline counts the trace (a spreadsheet's one fetch) on both."""
    pcf, plain = _map_run(True), _map_run(False)
    rate = cost_draw(x360, plain, "analytic").busy_clk["texture"]  # one fetch at the rate alone
    for level in LEVELS:
        r_pcf, r_plain = cost_draw(ps3, pcf, level), cost_draw(ps3, plain, level)
        x_pcf, x_plain = cost_draw(x360, pcf, level), cost_draw(x360, plain, level)
        assert r_pcf.busy_clk["texture"] == r_plain.busy_clk["texture"], level
        if level == "roofline":
            assert x_pcf.busy_clk["texture"] == x_plain.busy_clk["texture"]
        else:
            assert x_pcf.busy_clk["texture"] >= 5 * rate, level
            if uses_real_lines(x360, level):  # the map is minified 2x: a point tap reads fewer
                assert x_plain.busy_clk["texture"] > rate  # lines than the bilinear footprint
                assert x_pcf.busy_clk["texture"] < 4 * x_plain.busy_clk["texture"] + rate
            assert x_pcf.busy_clk["alu"] > x_plain.busy_clk["alu"], level
        for c in (r_pcf, x_pcf):
            assert all(math.isfinite(v) and v >= 0 for v in c.busy_clk.values())
            assert c.ms > 0


def _branch_shader(sh):
    uv = sh.interp("uv", 2)
    lit = sh.branch(uv.x - 0.5, lambda: sh.shadow_pcf("shadow", uv, sh.mad(uv.y, 0.5, 0.25)),
                    lambda: sh.const(1.0))
    sh.export(0, lit)


def test_a_pcf_on_a_branch_side_costs_only_where_it_runs(x360, ps3):
    """The lowered fetches keep the branch's side: the left half of the screen skips them."""
    rng = np.random.default_rng(31)
    w, h = 64, 32
    tex = {"shadow": TextureBinding("shadow", D24, w, h)}
    stored = _d24(rng.random((h, w, 1)))
    d = Draw("pcf_branch", _branch_shader, {}, tex, {"shadow": stored},
             [RenderTarget("mask", get_format("R32F"), w, h)], Coverage(w, h))
    run = run_draw(d)
    out = run.outputs[0][..., 0]
    assert np.all(out[:, : w // 2] == 1.0)
    uv = eval_shader("uv", lambda sh: sh.export(0, sh.interp("uv", 2)), {}, {}, w, h).outputs[0]
    right = uv[:, w // 2:]
    ref = right[..., 1] * np.float32(0.5) + np.float32(0.25)
    assert np.array_equal(out[:, w // 2:].astype(np.float64),
                          brute_pcf(stored[..., 0], right[..., 0], right[..., 1], ref))
    def everywhere(sh):
        uv = sh.interp("uv", 2)
        sh.export(0, sh.shadow_pcf("shadow", uv, sh.mad(uv.y, 0.5, 0.25)))

    full = run_draw(Draw("pcf_all", everywhere, {}, tex, {"shadow": stored},
                         [RenderTarget("mask", get_format("R32F"), w, h)], Coverage(w, h)))
    for level in LEVELS:
        if level == "roofline":
            continue
        for m in (x360, ps3):
            half, whole = cost_draw(m, run, level), cost_draw(m, full, level)
            if evaluates_pixels(level):
                assert 0 < half.busy_clk["texture"] < whole.busy_clk["texture"], (m.name, level)
            else:  # no condition mask (analytic): every vector runs both sides
                assert half.busy_clk["texture"] == whole.busy_clk["texture"], (m.name, level)
