"""Issue 32, item 2: the levels that count only the trace and the coverage (``roofline``,
``analytic``) evaluate no pixel, cost an evaluated run and a traced-only one alike, and leave the
levels that read pixels (``vector``, ``cycle``) as they were."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from gpusim.cost.costing import cost_draw, evaluates_pixels, evaluation_for
from gpusim.cost.levels import LEVELS
from gpusim.draws import draw as draw_mod
from gpusim.draws import evaluation
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.errors import GpusimError
from gpusim.machines import load_machine
from gpusim.shader import evaluate as shader_evaluate
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.technique.registry import forget_everything
from gpusim.units.coverage import Coverage
from gpusim.validation import level_times, reproduce

ROOT = Path(__file__).resolve().parents[2]
ARGB = get_format("A8R8G8B8")
FAST = ("ssao_blur", "depth_restore", "msaa_resolve", "microbench")  # techniques whose rows run in seconds
TRACED = [lv for lv in LEVELS if not evaluates_pixels(lv)]


def fast_ids() -> list[str]:
    return [rid for rid, (tech, _) in reproduce.all_rows().items() if tech.NAME in FAST]


def forget_fast() -> None:
    for tech, _ in reproduce.all_rows().values():
        if tech.NAME in FAST:
            forget_everything(tech)


def no_evaluation(*args, **kwargs):
    raise AssertionError("a shader was evaluated on pixels")


def test_roofline_and_analytic_are_the_levels_that_evaluate_no_pixel():
    assert TRACED == ["roofline", "analytic"]


def forget_all() -> None:
    for tech, _ in reproduce.all_rows().values():
        forget_everything(tech)


@pytest.mark.parametrize("level", TRACED)
def test_the_rows_of_a_level_without_pixels_evaluate_no_shader_and_render_no_scene(monkeypatch, level):
    """With the shader interpreter and the scene rasterizer made to fail, every covered row is
    still predicted at ``level``: nothing evaluates a pixel (every technique's caches forgotten
    first, so that no earlier evaluation is reused)."""
    from gpusim.scene import raster

    forget_all()
    monkeypatch.setattr(draw_mod, "eval_shader", no_evaluation)
    monkeypatch.setattr(shader_evaluate.EvalBackend, "run", no_evaluation)
    monkeypatch.setattr(raster, "render", no_evaluation)
    rows = reproduce.predict_rows(level, keep_evaluations=False)
    assert len(rows) == len(reproduce.all_rows())
    assert all(r.predicted is not None and np.isfinite(r.predicted) for r in rows)
    forget_all()


def test_the_patched_interpreter_would_catch_an_evaluation(monkeypatch):
    """The check above is not empty: at a level that reads pixels the same patch fails."""
    forget_fast()
    monkeypatch.setattr(draw_mod, "eval_shader", no_evaluation)
    with pytest.raises(AssertionError, match="evaluated on pixels"):
        reproduce.predict_rows("vector", ids=fast_ids()[:1])
    forget_fast()


def test_the_vector_rows_are_the_reports_after_the_traced_levels_ran():
    """The fast techniques' vector rows, predicted after their roofline rows (whose traced-only
    evaluations their caches keep apart), are those of the committed report."""
    forget_fast()
    reproduce.predict_rows("roofline", ids=fast_ids())
    got = {r.id: r.predicted for r in reproduce.predict_rows("vector", ids=fast_ids())}
    with open(ROOT / "reports" / "reproduction.csv") as f:
        want = {r["id"]: float(r["predicted"]) for r in csv.DictReader(f)
                if r["level"] == "vector" and r["id"] in got and r["predicted"]}
    assert want and set(want) == set(got)
    for rid, value in want.items():
        assert got[rid] == pytest.approx(value, rel=1e-6, abs=1e-9), rid
    forget_fast()


def branchy_draw(w: int = 64, h: int = 32) -> Draw:
    """A draw whose fetch and a dynamic branch's taken side depend on the pixels."""

    def shader(sh):
        c = sh.tfetch("t", sh.interp("uv", 2), filter="bilinear")
        out = sh.branch(sh.add(sh.swizzle(c, "x"), sh.const(-0.5)), lambda: sh.mul(c, c), lambda: c)
        sh.export(0, out)

    tex = {"t": TextureBinding("t", ARGB, 256, 256)}
    rng = np.random.default_rng(3)
    texels = {"t": ARGB.round_trip(rng.uniform(0, 1, (256, 256, 4)).astype(np.float32))}
    return Draw("branchy", shader, {}, tex, texels, [RenderTarget("rt", ARGB, w, h)], Coverage(w, h))


@pytest.mark.parametrize("mname", ["x360", "ps3"])
@pytest.mark.parametrize("level", TRACED)
def test_an_evaluated_and_a_traced_run_cost_the_same_at_a_level_without_pixels(mname, level):
    m = load_machine(mname)
    d = branchy_draw()
    evaluated = run_draw(d, machine=m)
    with evaluation.traced_only():
        traced = run_draw(d, machine=m)
    assert evaluated.evaluated and not traced.evaluated
    assert traced.fetch_coords == [] and traced.branch_masks == {}
    assert cost_draw(m, evaluated, level) == cost_draw(m, traced, level)


def test_a_traced_run_is_refused_at_a_level_that_reads_pixels():
    m = load_machine("x360")
    with evaluation.traced_only():
        traced = run_draw(branchy_draw(), machine=m)
    with pytest.raises(GpusimError, match="traced without its pixels"):
        cost_draw(m, traced, "vector")


def test_a_traced_run_leaves_its_target_zero_or_what_it_held():
    d = branchy_draw(8, 4)
    with evaluation.traced_only():
        run = run_draw(d)
    assert run.outputs[0].shape == (4, 8, 4) and not run.outputs[0].any()


def test_evaluation_for_follows_the_level_and_the_cache_keeps_the_kinds_apart():
    calls = []

    @evaluation.cache(maxsize=4)
    def held(x):
        calls.append(evaluation.pixels())
        return evaluation.pixels()

    with evaluation_for("roofline"):
        assert held(1) is False and held(1) is False
    with evaluation_for("vector"):
        assert held(1) is True
    assert calls == [False, True]
    held.cache_clear()
    assert held.cache_info().currsize == 0


def test_an_unknown_level_is_one_clear_error():
    with pytest.raises(GpusimError, match="unknown fidelity level"):
        evaluation_for("spreadsheet")


def test_each_timed_level_runs_in_its_own_process_with_the_same_rows():
    """``timed_levels`` predicts a level in a process of its own (nothing loaded or computed by
    another level is reused) and reads back exactly the rows ``predict_rows`` gives here."""
    got = level_times.timed_levels(["analytic"])["analytic"]
    here = {r.id: r for r in reproduce.predict_rows("analytic", keep_evaluations=False)}
    assert got.run_s > 0 and {r.id: r for r in got.rows} == here


def test_a_level_run_that_fails_is_one_line():
    with pytest.raises(GpusimError, match=r"^the exact level's run failed: .*exact") as info:
        level_times.rows_in_own_process("exact")
    assert "\n" not in str(info.value)


def test_timing_the_levels_imports_no_costing():
    """The command that starts and times each level's process loads none of the costing or
    techniques itself, so its own start-up adds nothing to the level it runs."""
    import subprocess
    import sys

    code = ("import sys; import gpusim.cli, gpusim.validation.level_times; "
            "print(sorted(m for m in sys.modules if m.startswith(('gpusim.cost.costing', "
            "'gpusim.validation.reproduce', 'numpy', 'passes'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_one_level_of_a_fresh_process_is_timed_there_from_its_start():
    """``gpusim reproduce --levels LEVEL``: one level asked of a process that has predicted
    nothing runs in that process (no second one is started), with the rows ``predict_rows``
    gives and a run time counted from the process's start."""
    import dataclasses
    import json
    import subprocess
    import sys

    code = ("import dataclasses, json, subprocess, sys\n"
            "def refuse(*a, **k): raise AssertionError('a second process was started')\n"
            "subprocess.run = refuse\n"
            "from gpusim.validation.level_times import timed_levels\n"
            "run = timed_levels(['roofline'])['roofline']\n"
            "print(json.dumps({'run_s': run.run_s, 'rows': [dataclasses.asdict(r) for r in run.rows]}))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    got = json.loads(done.stdout)
    here = [json.loads(json.dumps(dataclasses.asdict(r)))
            for r in reproduce.predict_rows("roofline", keep_evaluations=False)]
    assert got["rows"] == here and got["run_s"] > 0


def test_a_process_knows_its_age():
    import time

    first = level_times.process_age_s()
    if first is None:
        pytest.skip("this system keeps no record of a process's start")
    time.sleep(0.05)
    assert 0 < first < level_times.process_age_s() - 0.049
