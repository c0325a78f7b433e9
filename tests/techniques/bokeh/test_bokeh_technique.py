"""The bokeh technique (passes/bokeh/technique.py, passes/bokeh/variants.py): every variant's frame on both
machines, the passes' resolves from the frame graph, the hex_vs_gauss rows from the byte and tap
counters, the images, bad parameters and the numerical extremes. Small frames (320x180 source,
160x90 blur buffers; the rows at a 640x360 source), each evaluation shared through the
technique's caches."""
from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from gpusim.errors import GpusimError
from gpusim.machines import load_machine
from gpusim.validation.reproduce import run_row
from gpusim.validation.row_exceptions import TOLERANCE_PCT
from gpusim.records.rows import Row
from passes.bokeh import technique as bokeh
from passes.bokeh import variants as bv

SMALL = dict(width=320, height=180)
LEVEL = "vector"
BUILT = ("gauss", "box", "skewed_box", "hex7", "hex_mrt5", "hex_mrt4")
FP16_STEP = 2.0 ** -11


@lru_cache(maxsize=None)
def machine(name):
    return load_machine(name)


@lru_cache(maxsize=None)
def frame(variant, mname):
    return bokeh.run(bokeh.Params(variant=variant, **SMALL), machine(mname), LEVEL)


def test_the_registry_holds_the_talks_variants():
    assert set(BUILT) <= set(bv.VARIANTS)
    p = bv.BlurSetup("hex_mrt4", taps=17)
    p1, p2 = bv.passes_of(p)
    assert [t.name for t in p1.targets] == ["hex_mrt4_mrt0", "hex_mrt4_mrt1"]
    assert p1.bindings == {"src": bv.COC_COLOUR} and set(p2.bindings.values()) == {"hex_mrt4_mrt0", "hex_mrt4_mrt1"}
    assert all(t.width == 640 and t.height == 360 for t in p1.targets)
    counts = {v: len(bv.passes_of(replace(p, variant=v))) for v in BUILT}
    assert counts == {"gauss": 2, "box": 2, "skewed_box": 2, "hex7": 7, "hex_mrt5": 2, "hex_mrt4": 2}


def test_a_module_adds_a_variant_in_one_line():
    name = "test_only_single_box"
    try:
        bv.variant(name)(lambda p: bv.passes_of(replace(p, variant="box"))[:1])
        assert len(bv.passes_of(bv.BlurSetup(name))) == 1
    finally:
        bv.VARIANTS.pop(name, None)


def test_draw_args_reach_the_draw_with_the_frames_buffers():
    seen = []

    def one_box(p):
        (first, _) = bv.passes_of(replace(p, variant="box"))
        viewport = lambda buffers: seen.append(sorted(buffers)) or None  # noqa: E731
        return (replace(first, draw_args=(("viewport", viewport),)),)

    try:
        bv.variant("test_only_draw_args")(one_box)
        ev = bokeh.evaluate_frame(bokeh.Params(variant="test_only_draw_args", **SMALL),
                                  *bokeh._source(bokeh.Params(**SMALL)))
        assert ev.blur_names == ("box_1",) and seen == [[bv.COC_COLOUR, bokeh.SCENE_COLOUR, bokeh.SCENE_DEPTH]]
    finally:
        bv.VARIANTS.pop("test_only_draw_args", None)


def test_registered_by_name():
    """Through the entry-point group (pyproject's ``bokeh = "passes.bokeh.technique"``, once installed)."""
    from gpusim.technique import registry as technique

    tech = technique.get("bokeh")
    assert tech.NAME == "bokeh" and [r.id for r in tech.ROWS] == [r.id for r in bokeh.ROWS]
    assert technique.report_section(tech) is not None


@pytest.mark.parametrize("mname", ["x360", "ps3"])
@pytest.mark.parametrize("variant", BUILT)
def test_every_variant_runs_on_both_machines(variant, mname):
    f = frame(variant, mname)
    assert math.isfinite(f.total_ms) and f.total_ms > 0
    names = [pc.name for pc in f.passes]
    assert names[0] == "downsample" and names[-2:] == ["recover", "bloom_downsample"]
    assert [pc.bottleneck for pc in f.passes if pc.bottleneck.endswith(":none")] == []
    assert all(s.bottleneck != "none" for s in f.steps)
    assert np.isfinite(bokeh.evaluate_for(bokeh.Params(variant=variant, **SMALL), machine(mname))
                       .buffers[bokeh.BLOOM_INPUT]).all()


RESOLVES = {"gauss": 2, "box": 2, "skewed_box": 2, "hex7": 7, "hex_mrt5": 3, "hex_mrt4": 3}


@pytest.mark.parametrize("variant", BUILT)
def test_resolves_come_from_the_graph(variant):
    """On Xenos each target a later pass samples is resolved (hex_mrt4: MRT0, MRT1 and pass 2's
    target, the talk's 3 resolves); RSX resolves nothing."""
    p = bokeh.Params(variant=variant, **SMALL)
    got = bokeh.resolves_of(p)
    assert sum(len(v) for v in got.values()) == RESOLVES[variant]
    assert frame(variant, "x360").notes["bokeh"]["blur"]["resolves"] == RESOLVES[variant]
    assert not [s for s in frame(variant, "ps3").steps if s.kind == "resolve"]
    if variant == "hex_mrt4":
        assert got["hex_mrt4_pass1"] == ("hex_mrt4_mrt0", "hex_mrt4_mrt1")


def test_hex_mrt4_and_hex7_give_the_same_image():
    ev = {v: bokeh.evaluate(bokeh.Params(variant=v, **SMALL)) for v in ("hex7", "hex_mrt5", "hex_mrt4")}
    ref = ev["hex7"].buffers[ev["hex7"].result].astype(np.float64)
    for v in ("hex_mrt5", "hex_mrt4"):
        out = ev[v].buffers[ev[v].result].astype(np.float64)
        assert np.abs(out - ref).max() <= 6 * FP16_STEP * np.abs(ref).max()
    k7 = bokeh.kernel_images(bokeh.Params(variant="hex7", **SMALL))
    k4 = bokeh.kernel_images(bokeh.Params(variant="hex_mrt4", **SMALL))
    assert {"kernel", "kernel_rhombus0", "kernel_rhombus1", "kernel_rhombus2"} <= set(k7)
    np.testing.assert_allclose(k4["kernel"], k7["kernel"], atol=0.02)


def test_the_counters_count_the_talks_buffers():
    """gauss: reads 1 + 1, writes 1 + 1 buffers; hex_mrt4: reads 1 + 2, writes 2 + 1. Texture
    bytes: each sampled buffer once (its distinct lines); writes: the resolves (aligned to the
    resolve rectangle) on Xenos, the ROP's target bytes on RSX."""
    buf = 160 * 90 * 8
    for variant, reads, writes in (("gauss", 2, 2), ("hex_mrt4", 3, 3)):
        x = frame(variant, "x360").notes["bokeh"]
        assert x["buffer_bytes"] == buf and x["blur"]["texture_read_bytes"] == reads * buf
        assert x["blur"]["resolve_memory_bytes"] >= writes * buf
        ps3 = frame(variant, "ps3").notes["bokeh"]["blur"]
        assert ps3["memory_bytes"] == (reads + writes) * buf == ps3["texture_read_bytes"] + ps3["rop_bytes"]


@pytest.mark.parametrize("row", bokeh.ROWS, ids=lambda r: r.id)
def test_the_rows_within_tolerance(row):
    """Each row from the byte and tap counters, at a 640x360 source (the ratios do not depend on
    the size but through the resolve rectangle's rounding)."""
    small = Row(row.id, {**row.params, "width": 640, "height": 360}, row.machine, row.metric, row.against)
    value, f = run_row(bokeh, small, machine("x360"), LEVEL)
    published = {"bandwidth_bytes": 1.5, "blur_taps": 1.0}[row.metric]
    assert abs(value - published) / published * 100 <= TOLERANCE_PCT, value
    if row.metric == "blur_taps":
        assert value == pytest.approx(16 / 17)  # 4 rays of r = 8 against 2 x (2r + 1)
    assert bokeh.metric_steps(f, row.metric)


@pytest.mark.parametrize("changes,needle", [
    ({"variant": "disc9"}, "unknown variant"), ({"taps": 16}, "odd"), ({"f_stop": -2.0}, "f_stop"),
    ({"min_coc_px": 0.0}, "min_coc_px"), ({"focus_m": 0.001}, "focal_plane_m")])
def test_bad_params_are_one_line(changes, needle):
    with pytest.raises(GpusimError) as e:
        bokeh.check(bokeh.Params(**{**SMALL, **changes}))
    assert needle in str(e.value) and "\n" not in str(e.value)


def _extreme(colour_value, p):
    colour, z = bokeh._source(p)
    colour = np.full_like(colour, colour_value) if colour_value is not None else colour
    return bokeh.evaluate_frame(p, colour, z)


def test_coc_to_zero_is_nan_free():
    """A huge F-stop: every CoC at the floor; rgb / a still recovers the colour."""
    p = bokeh.Params(variant="hex_mrt4", f_stop=1e6, **SMALL)
    ev = _extreme(None, p)
    a = ev.buffers[bv.COC_COLOUR][..., 3]
    assert a.max() == pytest.approx(p.min_coc_px / p.max_coc_px, rel=1e-3)
    for name in (bokeh.RESULT, bokeh.BLOOM_INPUT):
        assert np.isfinite(ev.buffers[name]).all()


@pytest.mark.parametrize("variant", ["hex_mrt4", "gauss"])
def test_hdr_near_the_fp16_maximum_is_finite(variant):
    p = bokeh.Params(variant=variant, focus_m=0.5, border="clamp", **SMALL)
    ev = _extreme(65504.0, p)
    for name in (bv.COC_COLOUR, ev.result, bokeh.RESULT, bokeh.BLOOM_INPUT):
        assert np.isfinite(ev.buffers[name]).all(), name
    assert ev.buffers[bokeh.RESULT][..., :3].max() <= 65504.0


def test_edram_footprint_of_the_mrts():
    """A 160x90 fp16 x 2 MRT: 2 x 64bpp x 2 x 6 tiles of 2048: fits."""
    e = frame("hex_mrt4", "x360").notes["bokeh"]["edram"]["hex_mrt4_pass1"]
    assert e == {"targets": 2, "tiles": 2 * 2 * 2 * 6, "edram_tiles": 2048, "fits": True, "bands": 1,
                 "bytes": 48 * 5120, "edram_bytes": 10 * 2**20}
    assert frame("hex_mrt4", "ps3").notes["bokeh"]["edram"] == {}
    assert frame("hex_mrt4", "x360").notes["bokeh"]["edram_fp16_mrts_that_fit"] == 2048 // 24
    assert bokeh.fp16_targets_that_fit(bokeh.Params(), machine("x360")) == 5  # 640x360: 368 tiles each


def test_run_by_file_writes_the_images(tmp_path, capsys):
    from gpusim.cli import main

    # (the pictures need the pixels: a level that evaluates none, analytic, writes none)
    assert main(["run", "passes/bokeh/technique.py", "--machine", "x360", "--level", "vector",
                 "--set", "width=320", "--set", "height=180", "--set", "variant=hex7",
                 "--out", str(tmp_path / "vector")]) == 0
    names = {p.name for p in (tmp_path / "vector").glob("bokeh_*.png")}
    assert {"bokeh_input.png", "bokeh_coc.png", "bokeh_result.png", "bokeh_bloom_input.png",
            "bokeh_kernel.png", "bokeh_kernel_rhombus0.png"} <= names
    assert "hex7_combine" in capsys.readouterr().out
    assert main(["run", "passes/bokeh/technique.py", "--machine", "x360", "--level", "analytic",
                 "--set", "width=320", "--set", "height=180", "--set", "variant=hex7",
                 "--out", str(tmp_path / "analytic")]) == 0
    assert not set((tmp_path / "analytic").glob("bokeh_input.png"))


class _Data:
    """The report's records as the section reads them: this module's cached frames."""

    def frame(self, tech, mname, params):
        return frame(params["variant"], mname)

    def row(self, rid):
        return None


def test_report_section_lists_every_variant_on_both_machines(tmp_path):
    from passes.bokeh import report as bokeh_report

    md = "\n".join(bokeh_report.section(tmp_path, _Data()))
    for v in BUILT:
        assert f"### `{v}`" in md and (tmp_path / f"bokeh_{v}_kernel.png").is_file()
    assert md.count("x360: ") == md.count("ps3: ") == len(bv.VARIANTS)
    assert "2 fp16 MRTs take 48 of 2048 EDRAM tiles" in md
    assert (tmp_path / "bokeh_hex7_kernel_rhombus2.png").is_file()


def test_every_built_in_scene_gives_nan_free_output():
    """hex_mrt4 at a 160x90 source on every built-in scene (its own camera's lens)."""
    from gpusim.scene.format import available_scenes

    for scene in available_scenes():
        p = bokeh.Params(variant="hex_mrt4", scene=scene, width=160, height=90, focus_m=1.0)
        ev = bokeh.evaluate_frame(p, *bokeh._source(p))
        for name in (bv.COC_COLOUR, bokeh.RESULT, bokeh.BLOOM_INPUT):
            assert np.isfinite(ev.buffers[name]).all(), (scene, name)


def test_a_coc_floor_below_fp16_normal_is_refused_in_one_line():
    from passes.bokeh import technique as bokeh

    with pytest.raises(GpusimError, match="smallest normal"):
        bokeh.check(bokeh.Params(width=64, height=36, min_coc_px=1e-4, max_coc_px=16.0))
    bokeh.check(bokeh.Params(width=64, height=36, min_coc_px=1e-3, max_coc_px=16.0))
