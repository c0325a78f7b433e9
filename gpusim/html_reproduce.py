"""``gpusim reproduce --out DIR`` as one page, ``DIR/index.html``: every published row at every
fidelity level, filterable by table, platform and level, with the report's two plots.

The page reads the records the report computed (each level's ``LevelRun``, the rows no
technique sets up yet) and the PNGs ``report.write_report`` wrote (inlined as data URIs). One
table row per published row and level: the published figure, the prediction and its error, and
for a released row its blind prediction and blind error. A view only: nothing here costs a row.
"""
from __future__ import annotations

from pathlib import Path

from gpusim.atomic import write_text
from gpusim.html_page import Column, esc, figure, number, page, plain_table, png_data_uri, table
from gpusim.reproduce import LevelRun
from gpusim.row_kinds import row_kind
from gpusim.rows import RowResult
from gpusim.views import _fmt_pub

PAGE_NAME = "index.html"
ROWS_TABLE_ID = "rows"
PLOTS = (("work_precision.png", "error against run time, per fidelity level"),
         ("reproduction.png", "predicted against published"))
COLUMNS = (Column("row id", "id"), Column("table", "table"), Column("platform", "platform"),
           Column("level", "level"), Column("kind", "kind"), Column("published", "published"),
           Column("published (mid)", "published_mid", True), Column("predicted", "predicted", True),
           Column("error %", "error_pct", True), Column("|error| %", "abs_error_pct", True),
           Column("blind prediction", "blind", True), Column("blind error %", "blind_error_pct", True),
           Column("bottleneck", "bottleneck"), Column("status", "status"))


def row_parts(row_id: str) -> tuple[str, str]:
    """(table, platform) of a published row id ``<table>.<variant>.<platform>.<metric>``."""
    parts = row_id.split(".")
    return parts[0], (parts[-2] if len(parts) >= 3 else "")


def _mid(published) -> float | None:
    if published is None:
        return None
    if isinstance(published, (tuple, list)):
        return (published[0] + published[1]) / 2
    return float(published)


def _row(r: RowResult, level: str) -> tuple[list, dict]:
    tbl, platform = row_parts(r.id)
    abs_err = None if r.error_pct is None else abs(r.error_pct)
    cells = [r.id, tbl, platform, level, row_kind(r.id), _fmt_pub(r.published), _mid(r.published),
             r.predicted, r.error_pct, abs_err, r.blind_prediction, r.blind_error_pct,
             r.bottleneck or "-", r.status]
    return cells, {"table": tbl, "platform": platform, "level": level}


def reproduction_page(by_level: dict[str, LevelRun], not_set_up: list[RowResult], out: Path) -> str:
    """The page's HTML: ``by_level`` the costed levels' rows and run times, ``not_set_up`` the
    published rows no technique covers (listed once, level ``-``), ``out`` where the plots are."""
    rows, data = [], []
    for level, run in by_level.items():
        for r in run.rows:
            cells, d = _row(r, level)
            rows.append(cells)
            data.append(d)
    for r in not_set_up:
        cells, d = _row(r, "-")
        rows.append(cells)
        data.append(d)
    filters = {name: sorted({d[name] for d in data}) for name in ("table", "platform")}
    filters["level"] = list(by_level) + (["-"] if not_set_up else [])
    summary = plain_table(
        ["level", "published rows", "median |error| %", "max |error| %", "run time (s)"],
        [[run.level, len(run.errors), number(run.median_abs_error_pct, 3),
          number(run.max_abs_error_pct, 3), f"{run.run_s:.3f}"] for run in by_level.values()])
    plots = "".join(figure(png_data_uri(out / name), caption, wide=True) for name, caption in PLOTS
                    if (out / name).is_file())
    n_rows = len({r[0] for r in rows})
    body = [f"<p>{n_rows} published rows ({len(not_set_up)} not set up yet) at "
            f"{len(by_level)} fidelity levels ({esc(', '.join(by_level))}). Error: relative to the "
            "published number (0 inside a published range). Blind prediction: for a row whose "
            "figure was withheld when it was predicted and released since, the prediction made "
            'before the release. The full report: <a href="reproduction.md">reproduction.md</a>, '
            '<a href="reproduction.csv">reproduction.csv</a>.</p>',
            "<h2>Error per fidelity level</h2>", summary,
            "<h2>Plots</h2>", plots or '<p class="muted">No plots were written.</p>',
            "<h2>Every row at every level</h2>",
            table(ROWS_TABLE_ID, COLUMNS, rows, data, filters)]
    return page("gpusim reproduction", "\n".join(body))


def write_reproduction_page(by_level: dict[str, LevelRun], not_set_up: list[RowResult],
                            out: Path) -> Path:
    """Write ``out/index.html`` beside the report ``report.write_report`` wrote into ``out``."""
    path = Path(out) / PAGE_NAME
    write_text(path, reproduction_page(by_level, not_set_up, Path(out)))
    return path
