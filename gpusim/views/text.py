"""Views of result records: text tables, PNG images, CSV and resolved-config files.

Nothing here computes a cost; every function reads records (``RowResult``, ``FrameResult``).
Files are written to a temporary name and renamed, so no half-written file is left behind.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gpusim.io.atomic import write_text
from gpusim.records.frame import FrameResult
from gpusim.views.frame_trace import write_frame_trace
from gpusim.views.png import write_png  # the one array-image writer (the reports import it from here)
from gpusim.records.rows import NOT_SET_UP, LevelRun, RowResult
from gpusim.views.timeline import write_chrome_trace, write_timeline_png


def _fmt_pub(v) -> str:
    if v is None:
        return "withheld"
    if isinstance(v, (tuple, list)):
        return f"{v[0]:g}-{v[1]:g}"
    return f"{v:g}"


def rows_table(rows: list[RowResult]) -> str:
    """One line per row; a released row also gives its blind prediction and blind error, a row
    no technique sets up yet says so."""
    head = (f"{'row id':48s} {'published':>10s} {'predicted':>10s} {'error %':>8s}  "
            f"{'bottleneck':12s} {'blind':>8s} {'blind %':>8s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r.status == NOT_SET_UP:
            lines.append(f"{r.id:48s} {_fmt_pub(r.published):>10s} {'not set up':>10s}")
            continue
        err = "-" if r.error_pct is None else f"{r.error_pct:+.1f}"
        blind = "" if r.blind_prediction is None else f"{r.blind_prediction:8.4g} {r.blind_error_pct:+8.1f}"
        lines.append(f"{r.id:48s} {_fmt_pub(r.published):>10s} {r.predicted:10.4f} {err:>8s}  "
                     f"{r.bottleneck:12s} {blind}".rstrip())
    done = [r for r in rows if r.status != NOT_SET_UP]
    errs = [abs(r.error_pct) for r in done if r.error_pct is not None]
    if errs:
        released = [r for r in done if r.blind_error_pct is not None]
        blind = [abs(r.blind_error_pct) for r in released]
        today = [abs(r.error_pct) for r in released if r.error_pct is not None]
        lines.append(f"level {done[0].level}: {len(errs)} published rows, median |error| "
                     f"{np.median(errs):.1f}%, max {max(errs):.1f}%; "
                     f"{sum(r.withheld for r in done)} withheld rows predicted"
                     + (f"; {len(blind)} released rows, median |blind error| {np.median(blind):.1f}%"
                        f" (max {max(blind):.1f}%), today {np.median(today):.1f}% (max {max(today):.1f}%)"
                        if blind and today else ""))
    missing = len(rows) - len(done)
    if missing:
        lines.append(f"{missing} published rows not set up yet (no technique covers them)")
    return "\n".join(lines)


def frame_table(frame: FrameResult) -> str:
    lines = [f"{frame.technique} on {frame.machine.name} ({frame.level}): {frame.total_ms:.4f} ms"]
    for p in frame.passes:
        lines.append(f"  {p.name:12s} {frame.pass_ms(p):8.4f} ms  {p.bottleneck}")
        for s in p.steps:
            busy = ", ".join(f"{k} {v}" for k, v in s.busy_clk.items())
            lines.append(f"    {s.name:18s} {s.ms:8.4f} ms  {s.total_clk:8d} clk  "
                         f"bottleneck {s.bottleneck:9s} [{busy}]")
    for lo in frame.left_out:
        lines.append(f"  left out: {lo.what} ({lo.why}), saved {lo.saved_ms:.4f} ms")
    for name, sched in frame.timelines.items():
        cpu = ", ".join(f"{t.name} {t.start_ms:.4f}-{t.end_ms:.4f}" for t in sched.tasks if t.kind == "cpu")
        lines.append(f"  timeline ({name}): frame {sched.frame_ms:.4f} ms; "
                     + (f"CPU jobs (ms) {cpu}" if cpu else f"{len(sched.tasks)} GPU tasks, no CPU job"))
    return "\n".join(lines)


def json_text(doc, **kwargs) -> str:
    """``doc`` as strict JSON, indented: a NaN or an infinity, which JSON has no way to write,
    is a ``ValueError`` here instead of the bare ``NaN`` a JSON reader refuses."""
    return json.dumps(doc, allow_nan=False, indent=1, **kwargs)


def write_run(frame: FrameResult, out: Path) -> None:
    """Images (PNG), the per-draw cost table (CSV), the listings, the GPU trace of the frame
    (Chrome trace JSON), any CPU/GPU timelines and the resolved configuration."""
    for name, img in frame.images.items():
        if img.size:
            write_png(out / f"{frame.technique}_{name}.png", img)
    write_text(out / "draws.csv", frame.draws().to_csv(index=False))
    write_text(out / "listings.txt", "\n\n".join(frame.listings.values()) + "\n")
    write_frame_trace(frame, out / f"{frame.technique}_gpu.trace.json")
    if frame.timelines:
        for name, schedule in frame.timelines.items():
            stem = f"{frame.technique}_timeline_{name}"
            write_timeline_png(schedule, out / f"{stem}.png",
                               title=f"{frame.technique} on {frame.machine.name}, "
                               + ("GPU passes in order" if name == "stream" else f"CPU jobs kicked by {name}"))
            write_chrome_trace(schedule, out / f"{stem}.trace.json")
    config = {"technique": frame.technique, "params": frame.params, "level": frame.level,
              "machine": frame.machine.resolved()}
    write_text(out / "config.json", json_text(config, sort_keys=True) + "\n")
    write_text(out / "result.json", json_text(frame.to_json()) + "\n")


def small_image(img: np.ndarray, edge: int = 640) -> np.ndarray:
    """A nearest-neighbour reduction for the report's pictures (keeps the repository small)."""
    step = max(1, int(np.ceil(img.shape[1] / edge)))
    return img[::step, ::step]


def levels_table(runs: list[LevelRun]) -> list[str]:
    """The error-against-run-time table (markdown lines): one row per fidelity level."""
    md = ["| level | published rows | median abs error | max abs error | run time end to end (s) |",
          "|---|---|---|---|---|"]
    for r in runs:
        md.append(f"| `{r.level}` | {len(r.errors)} | {r.median_abs_error_pct:.1f}% | "
                  f"{r.max_abs_error_pct:.1f}% | {r.run_s:.3f} |")
    return md
