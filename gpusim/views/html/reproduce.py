"""``gpusim reproduce --out DIR`` as one page, ``DIR/index.html``: every published row at every
fidelity level, filterable by table, platform and level, with the report's two plots and an
inline SVG of predicted against published whose points name their rows.

The page reads the records the report computed (each level's ``LevelRun``, the rows no
technique sets up yet) and the PNGs ``report.write_report`` wrote (inlined as data URIs). One
table row per published row and level: the published figure, the prediction and its error, and
for a released row its blind prediction and blind error. A view only: nothing here costs a row.
"""
from __future__ import annotations

import math
from pathlib import Path

from gpusim.io.atomic import write_text
from gpusim.cost.levels import MAIN_LEVEL
from gpusim.views.html.page import Column, esc, figure, number, page, plain_table, png_data_uri, table
from gpusim.validation.row_kinds import row_kind
from gpusim.records.row_id import RowId, midpoint, unit_of
from gpusim.records.rows import LevelRun, RowResult
from gpusim.views.text import _fmt_pub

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


def _row(r: RowResult, level: str) -> tuple[list, dict]:
    rid = RowId.parse(r.id)
    abs_err = None if r.error_pct is None else abs(r.error_pct)
    cells = [r.id, rid.table, rid.machine, level, row_kind(r.id), _fmt_pub(r.published),
             midpoint(r.published), r.predicted, r.error_pct, abs_err, r.blind_prediction,
             r.blind_error_pct, r.bottleneck or "-", r.status]
    return cells, {"table": rid.table, "platform": rid.machine, "level": level}


PLATFORM_COLOURS = {"x360": "#4e79a7", "ps3": "#e15759"}
SCATTER_PX = (520, 400)
SCATTER_MARGIN_PX = 48


def scatter(rows: list[RowResult]) -> str:
    """Predicted against published, log-log, an inline SVG: one point per row with both
    values (a range at its midpoint), coloured by platform, its id and figures in its tooltip;
    the diagonal is a perfect prediction, the dashed lines +-10%."""
    pts = [(r, midpoint(r.published), r.predicted) for r in rows
           if r.predicted is not None and midpoint(r.published) is not None
           and midpoint(r.published) > 0 and r.predicted > 0]
    if not pts:
        return ""
    vals = [v for _, a, b in pts for v in (a, b)]
    lo, hi = math.log10(min(vals) / 1.5), math.log10(max(vals) * 1.5)
    w, h = SCATTER_PX
    m = SCATTER_MARGIN_PX

    def x(v):
        return m + (math.log10(v) - lo) / (hi - lo) * (w - 2 * m)

    def y(v):
        return h - m - (math.log10(v) - lo) / (hi - lo) * (h - 2 * m)

    a, b = 10 ** lo, 10 ** hi
    lines = [f'<line x1="{x(a):.1f}" y1="{y(a):.1f}" x2="{x(b):.1f}" y2="{y(b):.1f}" stroke="#888"/>']
    for f in (0.9, 1.1):
        lines.append(f'<line x1="{x(a):.1f}" y1="{y(a * f):.1f}" x2="{x(b / f if f > 1 else b):.1f}" '
                     f'y2="{y(min(b, b * f)):.1f}" stroke="#bbb" stroke-dasharray="4 3"/>')
    ticks = []
    for e in range(math.ceil(lo), math.floor(hi) + 1):
        v = 10.0 ** e
        ticks.append(f'<text x="{x(v):.1f}" y="{h - m + 16}" text-anchor="middle">{v:g}</text>'
                     f'<text x="{m - 6}" y="{y(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
    dots = []
    for r, pub, pred in pts:
        platform = RowId.parse(r.id).machine
        unit = unit_of(r.id)
        err = "" if r.error_pct is None else f", error {r.error_pct:+.1f}%"
        dots.append(f'<circle class="pt" data-row="{esc(r.id)}" cx="{x(pub):.1f}" cy="{y(pred):.1f}" '
                    f'r="4" fill="{PLATFORM_COLOURS.get(platform, "#777")}" fill-opacity="0.8">'
                    f"<title>{esc(r.id)}: published {esc(_fmt_pub(r.published))} {esc(unit)}, "
                    f"predicted {pred:.4g} {esc(unit)}{err}</title></circle>")
    legend = "".join(f'<circle cx="{m + 12}" cy="{m + 14 + 14 * k}" r="4" fill="{c}"/>'
                     f'<text x="{m + 22}" y="{m + 18 + 14 * k}">{esc(p)}</text>'
                     for k, (p, c) in enumerate(PLATFORM_COLOURS.items()))
    return (f'<svg id="scatter" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
            f'viewBox="0 0 {w} {h}" font-size="11" role="img" aria-label="predicted against published">'
            f'<rect x="{m}" y="{m}" width="{w - 2 * m}" height="{h - 2 * m}" fill="none" stroke="#ccc"/>'
            + "".join(lines) + "".join(ticks) + "".join(dots) + legend
            + f'<text x="{w / 2}" y="{h - 8}" text-anchor="middle">published (each row in its unit: ms or a ratio)</text>'
            f'<text x="12" y="{h / 2}" text-anchor="middle" transform="rotate(-90 12 {h / 2})">'
            f"predicted</text></svg>")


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
        ["level", "published rows", "median |error| %", "max |error| %", "run time end to end (s)"],
        [[run.level, len(run.errors), number(run.median_abs_error_pct, 3),
          number(run.max_abs_error_pct, 3), f"{run.run_s:.3f}"] for run in by_level.values()])
    plots = "".join(figure(png_data_uri(out / name), caption, wide=True) for name, caption in PLOTS
                    if (out / name).is_file())
    n_rows = len({r[0] for r in rows})
    main = MAIN_LEVEL if MAIN_LEVEL in by_level else next(iter(by_level))
    body = [f"<p>{n_rows} published rows ({len(not_set_up)} not set up yet) at "
            f"{len(by_level)} fidelity levels ({esc(', '.join(by_level))}). Error: relative to the "
            "published number (0 inside a published range). Blind prediction: for a row whose "
            "figure was withheld when it was predicted and released since, the prediction made "
            'before the release. The full report: <a href="reproduction.md">reproduction.md</a>, '
            '<a href="reproduction.csv">reproduction.csv</a>.</p>',
            "<h2>Error per fidelity level</h2>", summary,
            f"<h2>Predicted against published ({esc(main)})</h2>",
            '<p class="muted">Hover a point for its row.</p>' + scatter(by_level[main].rows),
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
