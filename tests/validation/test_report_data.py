"""The report's records computed once (``ReportData``): lookups by row and by run, the rows
table with released and not-set-up rows, the plot that skips rows without a prediction, and (slow)
that every frame the sections read is the one behind its row's prediction."""
from __future__ import annotations

import pytest

from gpusim.cost.levels import MAIN_LEVEL
from gpusim.machines import load_machine
from gpusim.technique import protocol
from gpusim.technique.params import make_params
from gpusim.views.plots import rows_vs_published
from gpusim.validation.report import rows_table
from gpusim.validation.report_data import ReportData, records_of, run_key
from gpusim.records.rows import LevelRun
from gpusim.validation.reproduce import all_rows
from gpusim.records.rows import NOT_SET_UP, RowResult
from gpusim.technique.registry import all_techniques
from passes.ssao_blur import technique as ssao_blur

SMALL = {"width": 64, "height": 32}


def _row(rid, predicted, level=MAIN_LEVEL, **kw):
    return RowResult(rid, "ssao_blur", "x360", level, predicted, kw.pop("published", 1.0),
                     False, kw.pop("error_pct", None), "texture", **kw)


@pytest.fixture(scope="module")
def data():
    frame = ssao_blur.run(make_params(ssao_blur.Params, SMALL), load_machine("x360"), MAIN_LEVEL)
    key = run_key(ssao_blur, "x360", SMALL)
    rows = [_row("t.small.x360.total_ms", frame.total_ms, error_pct=-1.0),
            _row("t.released.x360.total_ms", 0.5, error_pct=2.0, blind_prediction=0.4,
                 blind_error_pct=-20.0)]
    cycle = [_row(r.id, r.predicted * 1.1, "cycle") for r in rows]
    missing = [RowResult("t.missing.x360.total_ms", "", "x360", MAIN_LEVEL, None, None, True, None,
                         "none", status=NOT_SET_UP)]
    return ReportData({MAIN_LEVEL: LevelRun(MAIN_LEVEL, rows, 0.1), "cycle": LevelRun("cycle", cycle, 0.2)},
                      missing, {key: frame}, {"t.small.x360.total_ms": key})


def test_runs_are_found_by_row_and_by_parameters_spelled_either_way(data):
    frame = data.row_frame("t.small.x360.total_ms")
    assert data.frame(ssao_blur, "x360", SMALL) is frame
    assert data.find(ssao_blur, "x360", make_params(ssao_blur.Params, SMALL)) is frame
    assert data.find(ssao_blur, "x360", {**SMALL, "variant": ssao_blur.Params().variant}) is frame
    assert data.find(ssao_blur, "ps3", SMALL) is None
    with pytest.raises(KeyError, match="not the run of a covered row"):
        data.frame(ssao_blur, "x360", {})


def test_rows_by_level_and_the_levels_not_costed(data):
    assert data.rows == data.levels[MAIN_LEVEL].rows
    assert data.row("t.released.x360.total_ms", "cycle").predicted == pytest.approx(0.55)
    assert data.row("t.released.x360.total_ms", "roofline") is None
    with pytest.raises(KeyError):
        data.row("t.nowhere.x360.total_ms")


def test_the_rows_table_gives_blind_figures_and_lists_rows_not_set_up(data):
    md, csv_rows = rows_table(data, {})
    head = md[0].strip("| ").split(" | ")
    assert head == ["row id", "kind", "published", MAIN_LEVEL, "cycle", f"error ({MAIN_LEVEL})",
                    "blind prediction", "blind error", "LOO error", "bottleneck"]
    cells = {line.split(" | ")[0].strip("|` "): line.strip("| ").split(" | ") for line in md[2:]}
    assert set(cells) == {"t.small.x360.total_ms", "t.released.x360.total_ms", "t.missing.x360.total_ms"}
    assert cells["t.released.x360.total_ms"][6:8] == ["0.4000", "-20.0%"]
    assert cells["t.small.x360.total_ms"][6:8] == ["-", "-"]
    assert cells["t.missing.x360.total_ms"][3:5] == ["not set up", "not set up"]
    assert all(len(c) == len(head) for c in cells.values())
    assert len(csv_rows) == 4 and {r["id"] for r in csv_rows} == {"t.small.x360.total_ms",
                                                                  "t.released.x360.total_ms"}


def test_the_plot_leaves_out_rows_without_a_prediction(data, tmp_path):
    by_level = {lv: run.rows + data.not_set_up for lv, run in data.levels.items()}
    rows_vs_published(by_level, tmp_path / "rows.png")
    assert (tmp_path / "rows.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_each_rows_frame_is_the_run_behind_its_prediction(main_row_draws):
    """Each technique's frames, taken for its section, are the runs behind its rows'
    predictions (the session's ``predict_rows`` at the main level, as ``report_data`` costs
    them); they are dropped after it."""
    data = records_of({MAIN_LEVEL: LevelRun(MAIN_LEVEL, main_row_draws[0], 0.0)})
    assert list(data.levels) == [MAIN_LEVEL] and data.frames == {}
    for tech in all_techniques().values():
        with data.frames_of(tech):
            for rid, (t, row) in all_rows().items():
                if t is not tech:
                    continue
                value = protocol.metric(tech, data.row_frame(rid), row.metric)
                if row.against:
                    value /= protocol.metric(tech, data.frame(tech, row.machine,
                                                              {**row.params, **row.against}), row.metric)
                assert value == data.row(rid).predicted, rid
        assert not [k for k in data.frames if k[0] == tech.NAME]
