"""The benchmarks' own arithmetic: the numpy reference of the tiled lighting and the rule that
withholds a ratio taken on a busy machine (``benchmarks/timing.py``). The scripts are loaded from
their files, as ``tests/shader/test_xdk_corpus.py`` loads its counting script."""
from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str):
    if name in sys.modules:
        return sys.modules[name]
    if str(BENCH) not in sys.path:  # the scripts import their sibling ``timing``
        sys.path.insert(0, str(BENCH))
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("extra", [0, 40])
def test_all_pairs_lighting_is_the_per_light_lighting(extra, monkeypatch):
    """Every (pixel, light) pair at once, in blocks smaller than one tile's pixels and larger
    than several tiles', gives the one-light-at-a-time sums (float32 tolerance: the sums are
    taken in another order)."""
    ratios = _load("bench_ratios")
    from gpusim.technique.params import make_params
    from passes.tiled_deferred import technique as td

    p = make_params(td.Params, {"extra_lights": extra, "width": 150, "height": 90})  # border tiles
    li = ratios.lighting_inputs(p)
    assert li.visible.any()
    ref = ratios.light_per_light(li)
    assert np.count_nonzero(ref) > 0
    for block in (100, 5000, 1 << 22):
        monkeypatch.setattr(ratios, "PAIR_BLOCK", block)
        got = ratios.light_all_pairs(li)
        assert got.dtype == np.float32 and got.shape == ref.shape
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6)


def test_a_ratio_is_withheld_when_the_reference_spreads():
    timing = _load("timing")
    steady, busy = [1.0, 1.01, 1.02, 1.0, 1.05], [1.0, 1.4, 1.5, 1.3, 1.6]
    assert timing.withheld(steady) is None
    assert "busy" in timing.withheld(busy)
    assert "fewer than" in timing.withheld([1.0, 1.0])
    assert re.search(r"x\s+2\.0$", timing.ratio_line("ours", [2.0, 2.1, 2.2], "ref", steady))
    line = timing.ratio_line("ours", [2.0, 2.1, 2.2], "ref", busy)
    assert "ratio withheld" in line and f"{100 * timing.BUSY_SPREAD:.0f}%" in line


def test_interleaved_takes_the_samples_round_robin():
    timing = _load("timing")
    calls = []
    got = timing.interleaved({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")},
                             3, min_s=0.0)
    assert calls == ["a", "b"] + ["a", "b"] * 3  # one call each to size the batches, then rounds
    assert [len(v) for v in got.values()] == [3, 3]
