"""The reproduction report: ``gpusim reproduce --out DIR`` writes reproduction.md, a CSV, PNGs.

Every number in it comes from records computed in this run: row results at each fidelity level
(with each level's own run time), the fitted constants and their leave-one-out errors, the
per-pass costs, the scheduled listings and the images the kernels computed.

The rows and their frames are computed once, into a ``ReportData`` (``report_data``), and every
part of the report reads them from there: the rows table, the withheld rows' breakdowns, the
sensitivity table's baseline and each technique's section (``section(out, data)``). What still
runs the model is a run the records do not hold: a constant scaled (sensitivity), a constant
refitted (calibration, leave-one-out), a what-if or an alternative form in a technique's table.

Only what the part being written needs is held (issue 28: the report held every evaluation to
the end and peaked at 11 GB). The rows are costed a group of one technique and one parameter
set at a time (``gpusim.validation.reproduce.row_groups``), each group's images, traces and cache lines
dropped after it (``technique.forget``), and so are the runs of the sensitivity table, the
register of model choices and the predictions; a technique's frames are costed for its section
and dropped after it, and the sections are written first, so that no other part holds them.
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from gpusim import __version__
from gpusim.cost.levels import LEVELS, MAIN_LEVEL
from gpusim.io.atomic import save_figure, write_text
from gpusim.machines import load_machine
from gpusim.machines.schema import SCHEMA
from gpusim.records.frame import FrameResult
from gpusim.records.rows import LevelRun, RowResult
from gpusim.shader.corpus import xdk
from gpusim.technique.registry import forget, report_sections
from gpusim.validation import mechanisms, model_choices, predictions, ranking, row_moves
from gpusim.validation.calibrate import Fit, calibrate, leave_one_out
from gpusim.validation.extremes import report_section as extremes_section
from gpusim.validation.published import load_published
from gpusim.validation.report_data import ReportData, report_data
from gpusim.validation.reproduce import all_rows, row_groups, run_row
from gpusim.validation.row_kinds import row_kind
from gpusim.views.html.reproduce import write_reproduction_page
from gpusim.views.plots import pyplot, rows_vs_published
from gpusim.views.text import _fmt_pub, levels_table

MICRO_PREFIX = "micro."
"""The ids of the table ``micro``: the console's microbenchmarks."""

NOT_MODELLED = [
    "Per-draw cost: a Xenos draw's command-processor front end and its constant groups are fitted "
    "on the console's small-draw rows (xsdk M39) and overlap the draws around them; state "
    "changes, texture and program changes, and the register writes that hold a draw until the one "
    "before has finished (M39: constant groups do, and with big draws each waits out the last "
    "one's pixels) are not costed; RSX's per-draw cost is not modelled. Pipeline flush between "
    "passes: no cost. A Xenos resolve's EDRAM read runs at the EDRAM's sustained rate and pays "
    "nothing per resolve (the console timed one resolve size; register of model choices); its "
    "clear, which every console resolve timed also made, is not separable from the copy.",
    "Storage formats are the same on both machines: RSX has no one-channel fp16 texture or "
    "target (RPCS3 gcm_enums.h), so the SSAO's R16F linear depth would be Y16_X16_FLOAT, 32bpp, "
    "there; not modelled (measured: about +0.02 ms on the PS3 SSAO frame). Xenos resolve-remap "
    "textures hold the identity mapping: the tiled address function is not simulated.",
    "A full-screen quad's vertices and triangle set-up: no cost unless it meets a coarse test "
    "(then its 2 triangles and every tile it touches). Geometry draws pay their indices or "
    "vertices at the console's measured rates (xsdk M31); their vertex shader's ALU on the "
    "unified SIMDs is not costed, nor a post-transform cache (the console's indexed grid shows "
    "none).",
    "Texture cache capacity: a draw's working set is assumed to fit, so memory traffic is compulsory "
    "(distinct lines or texels); cache size is not public for either GPU.",
    "Xenos texture tiling: modelled as 32x32 tiles, row-major within a tile; the real micro-tiling "
    "differs, which changes which lines a vector touches.",
    "Interpolants: Xenos loads them into GPRs (counted); their set-up cost is not modelled. Offsets "
    "a fetch cannot encode become ALU adds rather than extra interpolants.",
    "RSX: the pass rate below one pass per pipe per clock is one fitted efficiency "
    "(fragment_issue_efficiency); its cause (texture cache behaviour on linear render-target "
    "surfaces, quad scheduling) is not modelled mechanistically. Leave-one-out shows the "
    "unfitted mechanism's error on the only ps3 training row.",
    "RSX register count assumes perfect packing of components; of these shaders only the ARGB "
    "blur's horizontal pass holds values in fp16 registers (its images on ps3 are evaluated at "
    "fp16, on x360 at fp32).",
    "Hi-Z and stencil reject whole tiles only (no fine early test); blending costs nothing on "
    "Xenos (inside EDRAM) beyond the 64bpp fill rate, and a read-modify-write of GDDR3 on RSX. "
    "RSX fp16 blend rate and Z compression are not modelled.",
    "SSAO: the 720p depth resolve is shared with the deferred lighting and not charged to AO; "
    "the AO pass runs on sky pixels too (the talk rejects sky only in the composite).",
    "HBAO is modelled branch-free: on a 64-wide vector both sides of a divergent branch run, so "
    "the SDK's early-outs are not credited, including its early return on the sky, which whole "
    "vectors could take (the report's HBAO table says how many). Its full-resolution depth-aware "
    "blur in Battlefield 3 is not modelled: it shares the SSAO's half-resolution blur.",
    "Consecutive draws do not overlap on the Xenos SIMDs: each draw's time is its busiest SIMD's "
    "(this is what makes 920 small tile draws cost 12.5% more than one merged draw).",
    "Tiled lighting: the GPU set-up of the tile draws and the command processor's fetch of "
    "constants through constant-buffer pointers cost nothing on the GPU. One lighting draw per "
    "tile and light type (the tile's material combination picks the shader permutation); the "
    "permutations' different costs are not modelled. CPU job durations are per-item model "
    "choices, not measurements. The GPU runs nothing else while the CPU jobs run. RSX fragment "
    "programs have no relative constant addressing: relative reads are modelled as a mov there too.",
]


def _err(e: float | None) -> str:
    return "-" if e is None else f"{e:+.1f}%"


def sensitivity(keys: list[tuple[str, str]], factors=(0.5, 2.0), level: str = MAIN_LEVEL,
                base: dict[str, float] | None = None) -> list[dict]:
    """For each model-choice constant: the largest change in any of its machine's rows at
    ``level`` when it is scaled (``cycle`` for a constant only that level reads).

    ``base`` (row id -> prediction at ``level``, as ``predict_rows`` gives it) is the baseline
    when the caller has it; without it the baseline is costed here. The scaled machines are
    runs no record holds, so they are always costed, a group of rows at a time
    (``row_groups``): each group's evaluations serve every scaled machine and are dropped
    after it."""
    machines = {name: load_machine(name) for name, _ in keys}
    scaled = {(name, key): [machines[name].with_values({key: _scaled(machines[name], key, f)},
                                                       "sensitivity") for f in factors]
              for name, key in keys}
    base = dict(base or {})
    worst = dict.fromkeys(keys, 0.0)
    for group in row_groups([tr for tr in all_rows().values() if tr[1].machine in machines]):
        for tech, row in group:
            if row.id not in base:
                base[row.id] = run_row(tech, row, machines[row.machine], level)[0]
            for name, key in keys:
                for mm in scaled[(name, key)] if name == row.machine else []:
                    pred, _ = run_row(tech, row, mm, level)
                    if base[row.id]:
                        worst[(name, key)] = max(worst[(name, key)], abs(pred / base[row.id] - 1) * 100)
        forget(group[0][0])
    return [{"machine": name, "constant": key, "value": machines[name][key],
             "unit": machines[name].constants[key].unit, "max_row_change_pct": worst[(name, key)],
             "level": level} for name, key in keys]


def _scaled(machine, key: str, factor: float) -> float:
    """``machine``'s ``key`` times ``factor``, kept inside the constant's range."""
    spec = SCHEMA[key]
    return min(max(machine[key] * factor, spec.lo), spec.hi)


def _breakdown(frame: FrameResult) -> str:
    return "; ".join(f"{s.name} {s.ms:.4f} ms ({s.bottleneck})" for s in frame.steps)


def withheld_section(rows: list[RowResult], breakdowns: dict[str, str]) -> list[str]:
    """The "Withheld rows: predictions" section (markdown lines): each withheld row's
    prediction and its frame's pass breakdown at the main level (``breakdowns``: row id ->
    ``_breakdown`` of its frame)."""
    md = ["## Withheld rows: predictions", "",
          "Predicted from the mechanisms; nothing was fitted to them. Pass breakdown at the main level.", "",
          "| row id | predicted | breakdown |", "|---|---|---|"]
    for r in rows:
        if r.withheld:
            md.append(f"| `{r.id}` | {r.predicted:.4f} | {breakdowns[r.id]} |")
    return md + [""]


def work_precision_plot(runs: list[LevelRun], path: Path) -> None:
    """Error on the published rows against each level's run time end to end (the evaluation its
    rows need included), one point per level (the median abs error; the bar reaches the max),
    log-log (matplotlib, headless)."""
    plt = pyplot()
    import matplotlib.ticker  # deferred with pyplot: matplotlib is slow to import

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for r in runs:
        med, mx = r.median_abs_error_pct, r.max_abs_error_pct
        ax.plot([r.run_s, r.run_s], [max(med, 1e-2), max(mx, 1e-2)], color="0.7", lw=1, zorder=1)
        ax.scatter([r.run_s], [max(med, 1e-2)], s=40, zorder=2, label=f"{r.level} (median)")
        ax.scatter([r.run_s], [max(mx, 1e-2)], s=30, marker="v", color="0.4", zorder=2)
        ax.annotate(r.level, (r.run_s, max(med, 1e-2)), textcoords="offset points", xytext=(6, -10),
                    fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("run time over all rows, end to end (s)")
    ax.set_ylabel("abs error on the published rows (%)")
    ax.set_title("work-precision: median (dot) and max (triangle) error per fidelity level", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def rows_table(data: ReportData, loo: dict[str, float]) -> tuple[list[str], list[dict]]:
    """The "Every row" table (markdown lines) and the CSV's rows: each covered row at every
    level, its error at the main level, a released row's blind prediction and blind error beside
    them, the leave-one-out error and the bottleneck; then the rows no technique sets up yet.
    Beside each id its kind (training, released-blind, published-only, withheld: ``row_kind``)."""
    published = load_published()
    kind = {rid: row_kind(rid) for rid in published}
    levels = list(data.levels)
    md = ["| row id | kind | published | " + " | ".join(f"{lv}" for lv in levels) +
          f" | error ({MAIN_LEVEL}) | blind prediction | blind error | LOO error | bottleneck |",
          "|---|---|---|" + "---|" * len(levels) + "---|---|---|---|---|"]
    preds = {lv: {r.id: r for r in run.rows} for lv, run in data.levels.items()}
    csv_rows = []
    for r in data.rows:
        pub = published.get(r.id)
        loo_err = pub.error_pct(loo[r.id]) if r.id in loo else None
        cells = " | ".join(f"{preds[lv][r.id].predicted:.4f}" for lv in levels)
        blind = (f"{r.blind_prediction:.4f} | {_err(r.blind_error_pct)}" if r.released else "- | -")
        md.append(f"| `{r.id}` | {kind.get(r.id, '-')} | {_fmt_pub(r.published)} | {cells} | "
                  f"{_err(r.error_pct)} | {blind} | {_err(loo_err)} | {r.bottleneck} |")
        for lv in levels:
            x = preds[lv][r.id]
            csv_rows.append({**x.to_json(), "kind": kind.get(r.id, "-"),
                             "published": _fmt_pub(x.published),
                             "loo_error_pct": loo_err if lv == MAIN_LEVEL else None})
    for r in data.not_set_up:
        blind = (f"{r.blind_prediction:.4f} | {_err(r.blind_error_pct)}" if r.released else "- | -")
        md.append(f"| `{r.id}` | {kind.get(r.id, '-')} | {_fmt_pub(r.published)} | "
                  + " | ".join("not set up" for _ in levels)
                  + f" | - | {blind} | - | - |")
    return md, csv_rows


def _pct(off: float) -> str:
    return "=" if abs(off) < 1e-9 else f"{off * 100:+.0f}%"


def xdk_schedule_section() -> list[str]:
    """Xenos schedule against the XDK compiler: the corpus shaders' counts (the compiler's,
    gpusim's, the difference) and the written reason where a held count is outside tolerance."""
    rows = xdk.rows(load_machine("x360"))
    facts = xdk.load_facts()
    src, corpus = facts["source"], facts["corpus"]
    md = ["## Xenos schedule against the XDK compiler", "",
          f"The XDK compiler's output for {len(rows)} Scaleform pixel shaders "
          f"({src['repository']}, `{src['path']}`; counted by `{src['counted_by']}`) beside "
          "gpusim's Xenos schedule of the same math written in gpusim's language "
          "(`gpusim/shader/corpus/xdk_shaders.py`, from the GL twins in "
          f"`{src['math_path']}`). Static counts: every instruction once, a loop body once "
          "(the box blurs' loops have a uniform bound; their per-trip body is the `loop` column). "
          "Each cell: compiler / gpusim (difference). Held: ALU and exec within "
          f"{xdk.TOLERANCE:.0%}, fetch and per-trip counts equal, or the reason written; "
          "co-issue and GPR counts are shown only.", "",
          "| shader | ALU | fetch | exec | co-issued | GPRs | loop trip ALU/fetch/exec | reason |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = [f"{r.compiler[k]} / {r.gpusim[k]} ({_pct(r.off(k))})" for k in xdk.COUNTS]
        loop = ("" if "loop_alu" not in r.compiler else
                " ; ".join(f"{r.compiler[k]} / {r.gpusim[k]}" for k in xdk.LOOP_COUNTS))
        reason = r.reason if r.misses() else ""
        md.append(f"| {r.name} | " + " | ".join(cells) + f" | {loop} | {reason} |")
    held = sum(1 for r in rows if not r.misses())
    md += ["", f"{held} of {len(rows)} shaders within tolerance on every held count. Over all "
           f"{corpus['pixel_shaders']} pixel shaders of the file, {corpus['coissued']} scalar "
           f"ops are co-issued, {corpus['coissued_beside_three_source_vector']} of them beside a "
           f"three-source vector op and {corpus['coissued_prev']} in a `*_prev` form after a "
           "`movs`: the rules gpusim's scheduler follows (gpusim/shader/xenos.py).", ""]
    return md


def ranking_section(data: ReportData) -> list[str]:
    """The "Order within each table" section (markdown lines): every published table of three
    or more variants, its variants in the talk's order and the model's, and Kendall's tau-b
    between them at the main level (``gpusim.validation.ranking``)."""
    published = {i: p.value for i, p in load_published().items()}
    predicted = {r.id: r.predicted for r in data.rows}
    md = ["## Order within each table", "",
          f"Each published table of {ranking.MIN_VARIANTS} or more variants (rows that differ only by "
          "their variant), smallest first, in the talk's order and in the model's at "
          f"`{MAIN_LEVEL}`, and Kendall's tau-b between the talk's figures and the predictions "
          "(1: the same order, -1: reversed; a published range counts as its midpoint). "
          + " ".join(f"`{k}` is left out: {why}." for k, why in ranking.NOT_VARIANTS.items()), "",
          "| table | talk's order | model's order | Kendall tau |", "|---|---|---|---|"]
    for r in ranking.rankings(published, predicted):
        md.append(f"| `{r.group}` | {r.talk_order} | {r.model_order} | {r.tau:.2f} |")
    return md + [""]


SENSITIVE = [("x360", "tex_latency_clk"), ("x360", "tex_lines_per_clk"), ("x360", "tex_line_bytes"),
             ("x360", "max_vectors_per_simd"), ("ps3", "tex_lines_per_clk"),
             ("ps3", "regs_full_occupancy"), ("ps3", "colour_samples_per_clk"),
             ("ps3", "hiz_tile_w_px"), ("ps3", "hiz_tile_h_px")]
"""The constants the sensitivity table scales at the main level."""
SENSITIVE_AT_CYCLE = [("ps3", "quads_in_flight_per_latency_clk")]
"""The constants it scales at ``cycle``, the only level that reads them."""


def write_report(out: Path, progress: bool = True,
                 levels: list[str] | None = None) -> dict[str, LevelRun]:
    """The report (``reproduction.md``, ``reproduction.csv`` and the page ``index.html``);
    ``levels`` (default: every level, always with the main one) are costed and timed in this
    one run, and returned. The rows are computed once (``report_data``) and every table and
    technique section reads them; each technique's frames are held for its section only."""
    steps = tqdm(total=5, desc="reproduce", disable=None if progress else True, unit="stage",
                 leave=False)  # None: on a terminal only
    data = report_data(list(levels or LEVELS))
    breakdowns: dict[str, str] = {}  # withheld row id -> its frame's pass breakdown

    @contextmanager
    def frames_for_section(tech):
        with data.frames_of(tech):
            yield
            breakdowns.update({r.id: _breakdown(data.row_frame(r.id)) for r in data.rows
                               if r.withheld and r.technique == tech.NAME})

    # written first, each technique's frames held for its section only; placed below
    sections = report_sections(out, data, around=frames_for_section)
    steps.update()
    fits: list[Fit] = calibrate(MAIN_LEVEL)
    steps.update()
    loo = leave_one_out(MAIN_LEVEL, known={r.id: r.predicted for r in data.rows})
    steps.update()
    table, csv_rows = rows_table(data, loo)
    md = _levels_part(data, out) + _rows_part(table) + _fits_part(data, fits, loo, out)
    md += _findings_part(data, breakdowns, out)
    steps.update()
    md += _sensitivity_part(data) + xdk_schedule_section() + sections
    md += extremes_section()  # the quick grid of gpusim extremes
    md += ["## What is not modelled", ""] + [f"- {t}" for t in NOT_MODELLED] + [""]
    steps.update()
    steps.close()
    write_text(out / "reproduction.md", "\n".join(md))
    write_text(out / "reproduction.csv", pd.DataFrame(csv_rows).to_csv(index=False))
    write_reproduction_page(data.levels, data.not_set_up, out)
    return data.levels


def _levels_part(data: ReportData, out: Path) -> list[str]:
    """The report's title, the error-against-run-time table of the levels costed and the two
    plots (written into ``out``)."""
    runs = list(data.levels.values())
    md = [f"# gpusim reproduction report (gpusim {__version__})", "",
          "Written by `gpusim reproduce --out reports`. Published figures: `reports/published.toml` "
          "(DICE, SIGGRAPH 2011, \"More Performance!\"). Main fidelity level: "
          f"`{MAIN_LEVEL}`.", ""]
    md += ["## Error against run time, per fidelity level", ""] + levels_table(runs)
    md += ["", "Run times are each level's over every row end to end, measured in this run "
           "(as `gpusim reproduce --levels all` measures them): each level in a process of its "
           "own, from its start (imports and the kernels it loads included) to its last row, its "
           "rows' evaluation included. `roofline` and `analytic` trace the shaders and evaluate "
           "no pixel (what they assume instead is in the README's level table); `vector` and "
           "`cycle` evaluate every draw. The `cycle` level simulates issue event by event "
           "(gpusim/units/issue.py): Xenos vectors on the SIMDs and the shared texture unit with "
           "GPR-limited residency and fetch latency, RSX quads on the quad pipes with "
           "register-limited quads in flight; ROP and memory busy are the `vector` level's, as "
           "floors.", ""]
    work_precision_plot(runs, out / "work_precision.png")
    md += ["![error against run time](work_precision.png)", ""]
    rows_vs_published({lv: r.rows for lv, r in data.levels.items()}, out / "reproduction.png")
    return md + ["![predicted against published](reproduction.png)", ""]


def _rows_part(table: list[str]) -> list[str]:
    """The "Every row" section around the rows table (``rows_table``)."""
    return ["## Every row", "",
            "Error: relative to the published number (0 inside a published range). Blind "
            "prediction and blind error: for a row whose figure was withheld when it was predicted "
            "and released since, the prediction made before the release and its error. LOO: the "
            "error when every fitted constant that trained on the row is refitted without it. "
            "A row no technique sets up yet is listed as not set up.", ""] + table + [""]


def _fits_part(data: ReportData, fits: list[Fit], loo: dict[str, float], out: Path) -> list[str]:
    """The fitted constants, the row-informed model choices (their register written into
    ``out``) and the in-sample and leave-one-out errors."""
    published = load_published()
    in_sample = [abs(r.error_pct) for r in data.rows if r.error_pct is not None]
    loo_errs = [abs(published[i].error_pct(v)) for i, v in loo.items()]
    on_micro = [f for f in fits if all(r.startswith(MICRO_PREFIX) for r in f.fitted_on)]
    micro_loo = [abs(published[i].error_pct(v)) for i, v in loo.items() if i.startswith(MICRO_PREFIX)]
    md = ["## Fitted constants", "",
          f"{len(fits)} fitted constants serve these rows: {len(on_micro)} fitted on the console's "
          f"own microbenchmarks (the table `micro`, training data), {len(fits) - len(on_micro)} on "
          "published rows of the talk; every other constant has a `source` "
          "(see `gpusim/machines/*.toml`). Fitting: `gpusim calibrate` (a scan of each constant's "
          "range, then golden-section search of squared relative error on the `fitted_on` rows).", "",
          "| machine | constant | value | unit | fitted on | rms error on its rows |",
          "|---|---|---|---|---|---|"]
    for f in fits:
        md.append(f"| {f.machine} | `{f.key}` | {f.value:g} | {f.unit} | "
                  f"{', '.join(f'`{r}`' for r in f.fitted_on)} | {f.rms_error_pct:.2f}% |")
    informed = model_choices.row_informed()
    model_choices.write_register(out, known={r.id: r.predicted for r in data.rows
                                             if r.predicted is not None})
    md += ["", f"Beside them, {len(informed)} row-informed model choices, each with its "
               f"alternatives and their effect on every row: [the register of model choices]"
               f"({model_choices.REGISTER_NAME}) ({', '.join(c.name for c in informed)}). "
               f"Degrees of freedom in all: {len(fits) + len(informed)}."]
    return md + ["", f"In-sample: median abs error {np.median(in_sample):.1f}%, max {max(in_sample):.1f}% "
                     f"over {len(in_sample)} published rows. Leave-one-out: median "
                     f"{np.median(loo_errs):.1f}%, max {max(loo_errs):.1f}%"
                     + (f"; on the {len(micro_loo)} micro rows median {np.median(micro_loo):.1f}%, "
                        f"max {max(micro_loo):.1f}%." if micro_loo else "."), ""]


def _findings_part(data: ReportData, breakdowns: dict[str, str], out: Path) -> list[str]:
    """Row moves, mechanisms, the order within each table, the withheld rows and the
    predictions without a published figure (their CSV written into ``out``)."""
    moves = row_moves.load()
    md = row_moves.section(moves)
    md += mechanisms.section(moves, {r.id: r.error_pct for r in data.rows})
    md += ranking_section(data)
    md += withheld_section(data.rows, breakdowns)
    preds = predictions.predict()  # rows no source publishes (each technique's PREDICTIONS)
    md += predictions.section(preds)
    predictions.write(out, preds)
    return md


def _sensitivity_part(data: ReportData) -> list[str]:
    """The sensitivity table: ``SENSITIVE`` at the main level, ``SENSITIVE_AT_CYCLE`` at
    ``cycle``, each against the rows' predictions at that level when the report costed it."""
    def baseline(level: str) -> dict[str, float] | None:
        run = data.levels.get(level)
        return None if run is None else {r.id: r.predicted for r in run.rows}

    sens = sensitivity(SENSITIVE, base=baseline(MAIN_LEVEL))
    sens += sensitivity(SENSITIVE_AT_CYCLE, level="cycle", base=baseline("cycle"))
    md = ["## Sensitivity of model choices", "",
          "Constants tagged [D] (not public). Each is halved and doubled; the column is the "
          "largest change it causes in any of its machine's rows, at the main level, or at "
          "`cycle` for a constant only that level reads.", "",
          "| machine | constant | value | unit | level | max row change |",
          "|---|---|---|---|---|---|"]
    for s in sens:
        md.append(f"| {s['machine']} | `{s['constant']}` | {s['value']:g} | {s['unit']} | "
                  f"{s['level']} | {s['max_row_change_pct']:.1f}% |")
    return md + [""]
