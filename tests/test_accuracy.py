"""Accuracy is a test: at the main fidelity level every never-withheld ``ssao_blur`` row is
predicted within 10% (issue 2's tolerance; the released ones are held in ``test_released_rows``),
every withheld row gets a finite positive prediction or is reported as not set up, and the
published figures gpusim reads are the contract file's (``shared/published/rows.toml``)."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from gpusim.levels import MAIN_LEVEL
from gpusim.published import Published, load_published

TOLERANCE_PCT = 10.0
TECHNIQUE = "ssao_blur"
SHARED_ROWS = Path(__file__).resolve().parents[2] / "shared" / "published" / "rows.toml"

_PUBLISHED = load_published()
PUBLISHED_IDS = [rid for rid, p in _PUBLISHED.items()
                 if rid.startswith(TECHNIQUE + ".") and not p.withheld and not p.released]
RELEASED_IDS = [rid for rid, p in _PUBLISHED.items() if rid.startswith(TECHNIQUE + ".") and p.released]
WITHHELD_IDS = [rid for rid, p in _PUBLISHED.items() if p.withheld]


@pytest.fixture(scope="module")
def predicted(main_rows):
    return main_rows


def test_there_is_something_to_check():
    assert len(PUBLISHED_IDS) >= 7 and len(RELEASED_IDS) >= 1 and len(WITHHELD_IDS) >= 1


def test_every_ssao_blur_row_is_predicted(predicted):
    assert set(PUBLISHED_IDS) | set(RELEASED_IDS) <= set(predicted)
    for r in predicted.values():
        assert r.level == MAIN_LEVEL
        assert r.id in _PUBLISHED, f"{r.id} is predicted but not in reports/published.toml"


@pytest.mark.parametrize("rid", PUBLISHED_IDS)
def test_published_row_within_tolerance(rid, predicted):
    r = predicted[rid]
    pub = _PUBLISHED[rid]
    assert not r.withheld and r.published == pub.value
    assert math.isfinite(r.predicted) and r.predicted > 0
    assert r.error_pct == pytest.approx(pub.error_pct(r.predicted))
    ref = pub.value if not isinstance(pub.value, tuple) else min(pub.value, key=lambda b: abs(b - r.predicted))
    independent = 0.0 if isinstance(pub.value, tuple) and pub.value[0] <= r.predicted <= pub.value[1] \
        else (r.predicted - ref) / ref * 100.0
    assert r.error_pct == pytest.approx(independent)
    assert abs(r.error_pct) <= TOLERANCE_PCT, (
        f"{rid}: predicted {r.predicted:.4f}, published {pub.value}, error {r.error_pct:+.1f}% "
        f"(bottleneck {r.bottleneck})")
    assert r.bottleneck and r.bottleneck != "none"


@pytest.mark.parametrize("rid", WITHHELD_IDS)
def test_withheld_row_has_a_prediction_or_is_not_set_up(rid, predicted):
    from gpusim.reproduce import not_set_up_rows
    from gpusim.rows import NOT_SET_UP

    if rid not in predicted:
        missing = {r.id: r for r in not_set_up_rows()}
        assert missing[rid].status == NOT_SET_UP and missing[rid].predicted is None
        assert missing[rid].withheld and missing[rid].error_pct is None
        return
    r = predicted[rid]
    assert r.withheld and r.published is None and r.error_pct is None
    assert isinstance(r.predicted, float) and math.isfinite(r.predicted) and r.predicted > 0, r.predicted
    assert r.bottleneck and r.bottleneck != "none"


def test_x360_totals_are_shader_plus_resolve(predicted):
    """The x360 rows of one variant are one frame: total = shader + resolve."""
    variants = {rid.split(".")[1] for rid in predicted if rid.startswith(TECHNIQUE + ".")}
    for v in variants:
        ids = [f"{TECHNIQUE}.{v}.x360.{m}" for m in ("shader_ms", "resolve_ms", "total_ms")]
        if all(i in predicted for i in ids):
            s, r, t = (predicted[i].predicted for i in ids)
            assert t == pytest.approx(s + r, rel=1e-9), v


# --- the published figures are the contract's ------------------------------------------------------

@pytest.fixture(scope="module")
def shared_rows():
    if not SHARED_ROWS.is_file():
        pytest.skip(f"no contract file at {SHARED_ROWS}")
    with open(SHARED_ROWS, "rb") as fh:
        return tomllib.load(fh)["row"]


def test_load_published_matches_shared_rows(shared_rows):
    mine = list(_PUBLISHED.values())
    assert [p.id for p in mine] == [r["id"] for r in shared_rows]
    for p, r in zip(mine, shared_rows):
        withheld = bool(r.get("withheld", False))
        assert p.withheld == withheld, p.id
        assert p.blind_prediction == r.get("blind_prediction"), p.id
        v = r.get("value")
        if withheld:
            assert v is None and p.value is None, p.id
        elif isinstance(v, list):
            assert p.value == tuple(float(x) for x in v), p.id
        else:
            assert isinstance(p.value, float) and p.value == float(v), p.id


# --- the error convention ---------------------------------------------------------------------------

def _pub(value, withheld=False) -> Published:
    return Published("synthetic.row.x360.total_ms", value, withheld, "ms", "slide")


@pytest.mark.parametrize("predicted,expected", [
    (2.0, 0.0), (2.2, 0.0), (2.5, 0.0),     # inside the range, bounds included
    (1.0, -50.0), (1.9, -5.0),              # below: relative to the lower bound
    (3.0, 20.0), (2.75, 10.0),              # above: relative to the upper bound
])
def test_error_pct_of_a_range(predicted, expected):
    assert _pub((2.0, 2.5)).error_pct(predicted) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("predicted,expected", [(0.5, 0.0), (0.55, 10.0), (0.45, -10.0), (1.0, 100.0),
                                                (0.0, -100.0)])
def test_error_pct_of_a_value(predicted, expected):
    assert _pub(0.5).error_pct(predicted) == pytest.approx(expected, abs=1e-12)


def test_error_pct_withheld_is_none():
    assert _pub(None, withheld=True).error_pct(0.3) is None
    assert _pub(0.5, withheld=True).error_pct(0.3) is None
    assert _pub(None).error_pct(0.3) is None
