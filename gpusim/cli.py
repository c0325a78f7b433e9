"""The ``gpusim`` command: reproduce, run, list, calibrate, render, sweep, plot, extremes.

Every bad input ends with one line ``gpusim: <what is wrong>`` on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import inspect
import json
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from gpusim import __version__
from gpusim.cost.levels import LEVELS, MAIN_LEVEL
from gpusim.draws import evaluation
from gpusim.errors import GpusimError
from gpusim.io import interrupt, outdir, progress
from gpusim.machines import available_machines, load_machine
from gpusim.technique import budget
from gpusim.technique import registry as technique
from gpusim.technique.params import describe, inapplicable, make_params, plain_number

# The commands' heavy imports (numpy, numba, pandas, matplotlib: validation, views, scene, sweep,
# the costing's listeners) stay inside the command that needs them, so that `gpusim --help`, `list`
# and a refused input start in a fraction of a second.

SCENE_DIR = Path(__file__).parent / "scene" / "builtin"


def _builtin_scenes() -> list[str]:
    """The built-in scene names, read from their directory (importing the scene package would
    load numba before ``--help`` can answer)."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.toml"))

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        where = self.prog.removeprefix("gpusim").strip()
        raise GpusimError(f"{where}: {message}" if where else message)


def _split_sets(pairs: list[str]) -> tuple[dict, dict]:
    """``--set`` items: ``machine.KEY=V`` goes to the machine, ``KEY=V`` to the technique."""
    machine, params = {}, {}
    for item in pairs or []:
        if "=" not in item:
            raise GpusimError(f"--set {item!r}: expected key=value")
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise GpusimError(f"--set {item!r}: empty key")
        if key.startswith("machine."):
            try:
                if not plain_number(value):
                    raise ValueError
                machine[key[len("machine."):]] = float(value)
            except ValueError:
                raise GpusimError(f"--set {item!r}: machine values are numbers") from None
        else:
            params[key] = value
    return machine, params


def _cmd_reproduce(args) -> int:
    if args.levels is not None:
        return _reproduce_levels(args)
    from gpusim.validation.reproduce import not_set_up_rows, predict_rows  # heavy: see the top

    out_dir = _prepare_out(args.out) if args.out is not None else None
    level = args.level or MAIN_LEVEL
    if out_dir is not None:  # the report costs every level: its rows are the table's
        from gpusim.validation.report import write_report  # heavy

        rows = write_report(out_dir, progress=not args.json)[level].rows
        out_dir = _commit_out(out_dir)
    else:
        with evaluation.without_pictures():  # the rows alone: no run's picture is read
            rows = predict_rows(level, keep_evaluations=False)
    rows = rows + not_set_up_rows(level)
    if args.json:
        print(json.dumps([r.to_json() for r in rows], indent=1))
        return 0
    from gpusim.validation.predictions import pointer_line  # heavy
    from gpusim.views.text import rows_table  # heavy

    print(rows_table(rows))
    print(pointer_line(out=out_dir))
    if out_dir is not None:
        print(f"wrote {out_dir / 'reproduction.md'}, {out_dir / 'reproduction.csv'} and {out_dir / 'index.html'}")
    return 0


def _reproduce_levels(args) -> int:
    """``--levels``: every chosen level costed and timed in one run: a table (or with ``--json`` a
    list of per-level objects), and with ``--out`` the report with those levels."""
    from gpusim.validation.level_times import parse_levels, timed_levels  # starts each level's process

    if args.level is not None:
        raise GpusimError("reproduce: give --level or --levels, not both")
    levels = parse_levels(args.levels)
    out_dir = _prepare_out(args.out) if args.out is not None else None
    if out_dir is not None:
        from gpusim.validation.report import write_report  # heavy: pandas, matplotlib

        by_level = write_report(out_dir, progress=not args.json, levels=levels)
        out_dir = _commit_out(out_dir)
    else:
        with evaluation.without_pictures():
            by_level = timed_levels(levels)
    runs = [by_level[lv] for lv in levels]
    if args.json:
        print(json.dumps([r.to_json() for r in runs], indent=1))
        return 0
    from gpusim.views.text import levels_table

    print("\n".join(levels_table(runs)))
    if out_dir is not None:
        print(f"wrote {out_dir / 'reproduction.md'}, {out_dir / 'work_precision.png'}, "
              f"{out_dir / 'reproduction.csv'} and {out_dir / 'index.html'}")
    return 0


def _cmd_run(args) -> int:
    msets, psets = _split_sets(args.set)
    machine = load_machine(args.machine, msets)
    tech = technique.get(args.technique)  # a registered name or a technique file
    params = make_params(tech.Params, psets)
    for note in inapplicable(params, psets):
        print(f"gpusim: note: {note}", file=sys.stderr)
    budget.check(tech, params)
    out_dir = _prepare_out(args.out) if args.out is not None else None
    frame = _run_into(tech, params, machine, args.level, out_dir)
    if out_dir is not None:
        out_dir = _commit_out(out_dir)
    from gpusim.views.text import frame_table, json_text  # heavy

    if args.json:
        print(json_text(frame.to_json()))
        return 0
    if args.listing:
        for name, text in frame.listings.items():
            print(text)
            print()
    print(frame_table(frame))
    if out_dir is not None:
        print(f"wrote images, draws.csv, the GPU trace (open it in ui.perfetto.dev) and index.html to {out_dir}")
    return 0


def _run_into(tech, params, machine, level: str, out_dir: Path | None):
    """The technique's checked frame (``technique.run_frame``), and with ``out_dir`` its files
    written there: images, draws, traces (the issue trace at the cycle level) and the page."""
    rec = None
    if out_dir is not None and level == "cycle":  # the issue trace: only then its recorder's imports
        from gpusim.views.issue_trace import IssueRecorder  # heavy

        rec = IssueRecorder()
    listener, sources = rec, None
    if out_dir is not None:  # the page shows each costed draw's shader source
        from gpusim.cost.listen import Listeners  # heavy (numpy)
        from gpusim.views.html.sources import ShaderSources  # heavy

        sources = ShaderSources()
        listener = Listeners(rec, sources)
    with progress.shown():
        frame = technique.run_frame(tech, params, machine, level, listener)
    if out_dir is not None:
        from gpusim.views.text import write_run  # heavy

        write_run(frame, out_dir)
        if rec is not None and rec.draws:
            from gpusim.views.issue_trace import write_issue_trace  # heavy

            write_issue_trace(rec, out_dir / f"{frame.technique}_issue.trace.json")
        from gpusim.views.html.run import write_run_page  # heavy

        write_run_page(frame, out_dir, sources.for_listings(frame.listings))
    return frame


def _list_techniques(refs: list[str]) -> dict:
    """``gpusim list``'s techniques: those named (names or files, each must load), else every
    registered one (one that fails to load is listed with its error, not fatal to the list).
    ``doc`` is the module docstring's first line, ``description`` all of it."""
    def entry(t, **extra) -> dict:
        full = inspect.cleandoc(t.__doc__ or "")
        return {"doc": full.splitlines()[0] if full else "", "description": full, **extra,
                "params": describe(t.Params)}

    if refs:
        out = {}
        for ref in refs:
            t = technique.get(ref)
            where = {"file": str(Path(ref).resolve())} if technique.is_file_ref(ref) else {}
            out[t.NAME] = entry(t, **where)
        return out
    out = {}
    for n in technique.names():
        try:
            out[n] = entry(technique.get(n))
        except GpusimError as exc:
            out[n] = {"doc": "", "error": str(exc), "params": []}
    return out


def _list_machines() -> dict:
    """``gpusim list``'s machines: every one of the machine folder with its description (one
    that fails to load, such as an overlay whose bases form a cycle, is listed with its error,
    not fatal to the list)."""
    out = {}
    for n in available_machines():
        try:
            out[n] = {"description": load_machine(n).description}
        except GpusimError as exc:
            out[n] = {"description": "", "error": str(exc)}
    return out


def _cmd_list(args) -> int:
    info = {
        "techniques": _list_techniques(args.techniques),
        "machines": _list_machines(),
        "levels": list(LEVELS),
    }
    if args.json:
        from gpusim.views.text import json_text  # heavy

        print(json_text(info, default=str))
        return 0
    print("techniques:")
    for n, t in info["techniques"].items():
        if "error" in t:
            print(f"  {n}: cannot be used: {t['error']}")
            continue
        print(f"  {n}: {t['doc']}" + (f" ({t['file']})" if "file" in t else ""))
        if args.techniques:  # named: its whole docstring, then its parameters
            for line in t["description"].partition("\n")[2].strip("\n").splitlines():
                print(f"    {line}".rstrip())
        for p in t["params"]:
            allowed = f" one of {', '.join(map(str, p['choices']))}" if p["choices"] else ""
            rng = {(False, False): "", (True, False): f" >= {p['min']}",
                   (False, True): f" <= {p['max']}",
                   (True, True): f" {p['min']}..{p['max']}"}[(p["min"] is not None, p["max"] is not None)]
            print(f"      {p['name']} = {p['default']!r} ({p['type']}{allowed}{rng}): {p['doc']}")
    print("machines:")
    for n, m in info["machines"].items():
        print(f"  {n}: cannot be used: {m['error']}" if "error" in m else f"  {n}: {m['description']}")
    print(f"levels: {', '.join(LEVELS)} (default {MAIN_LEVEL})")
    return 0


def _cmd_calibrate(args) -> int:
    from gpusim.validation.calibrate import calibrate, write_fits  # heavy

    fits = calibrate(args.level)
    for f in fits:
        print(f"{f.machine}.{f.key} = {f.value:g} {f.unit}  (fitted on {len(f.fitted_on)} row(s), "
              f"rms error {f.rms_error_pct:.2f}%)" + (f"  NOT A FIT: {f.problem}" if f.problem else ""))
    if args.write:
        write_fits(fits, args.level)
        print("wrote the fitted values into gpusim/machines/*.toml")
    return 0


def _cmd_render(args) -> int:
    from gpusim.scene.format import load_scene  # heavy: the scene package (numpy, numba)
    from gpusim.scene.raster import render  # deferred: numba kernels
    from gpusim.scene.tessellate import triangulate  # deferred: numba kernels
    from gpusim.views.gbuffer import write_gbuffer  # deferred: numba kernels

    scene = load_scene(args.scene)
    camera = scene.camera.resized(args.width, args.height)
    budget.check_estimate(f"render {scene.name}", budget.render_estimate(camera.width, camera.height))
    out_dir = _prepare_out(args.out)
    gb = render(scene, camera.width, camera.height)
    written = write_gbuffer(gb, scene, out_dir, triangulate(scene, camera).count)
    out_dir = _commit_out(out_dir)
    mats = ", ".join(f"{m}: {n}" for m, n in gb.material_pixels().items()) or "none"
    print(f"{scene.name} {gb.width}x{gb.height}: sky {100 * gb.sky_fraction:.1f}%, "
          f"pixels per material {{{mats}}}")
    print(f"wrote {len(written)} files to {out_dir}")
    return 0


def _cmd_sweep(args) -> int:
    from gpusim.sweep.command import sweep_main  # heavy (pandas)

    return sweep_main(args.spec, args.out, args.workers, args.scheduler, not args.no_progress)


def _cmd_plot(args) -> int:
    from gpusim.sweep.command import plot_main  # heavy (pandas, matplotlib)

    return plot_main(args.results, args.x, args.y, args.hue, args.out, args.where)


def _cmd_extremes(args) -> int:
    from gpusim.validation.extremes import extremes_main, load_targets  # heavy

    targets = load_targets(args.techniques, [args.machine] if args.machine is not None else None)
    out_dir = _prepare_out(args.out) if args.out is not None else None
    return extremes_main(targets, out_dir, args.quick)


def _prepare_out(path: str) -> Path:
    """The folder the command writes ``--out path`` into, made (and so proved writable) before
    any work is done: a staging folder, committed into ``path`` with a manifest written last
    (``_commit_out``, or ``main`` when the command ends), discarded if the command fails
    (``gpusim.io.outdir``)."""
    return outdir.stage(path)


def _commit_out(staging: Path) -> Path:
    """The command's files are written: commit them into its ``--out`` folder, before its results
    are printed (``gpusim.io.outdir.commit``); returns that folder, for the messages."""
    return outdir.commit(staging)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gpusim", description="Cost simulator of the Xbox 360 (Xenos) and PS3 (RSX) "
                "GPUs, reproducing the timings of DICE's SIGGRAPH 2011 talk 'More Performance!'.")
    p.add_argument("--version", action="version", version=f"gpusim {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("reproduce", help="compare the model with every published row it covers")
    r.add_argument("--json", action="store_true", help="print only a JSON list, one object per row")
    r.add_argument("--out", metavar="DIR", help="write reproduction.md, reproduction.csv and figures")
    r.add_argument("--level", choices=LEVELS, default=None, help=f"fidelity level (default {MAIN_LEVEL})")
    r.add_argument("--levels", metavar="LIST", help="'all' or comma-separated levels: each level's "
                   "error on the published rows and run time, measured in one run")
    r.set_defaults(func=_cmd_reproduce)

    u = sub.add_parser("run", help="simulate one technique on one machine")
    u.add_argument("technique", help="technique name (see gpusim list) or a technique file, path/to/my_technique.py")
    u.add_argument("--machine", required=True, help="x360, ps3, or a machine TOML file")
    u.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="technique parameter, or machine.KEY=VALUE for a machine constant")
    u.add_argument("--out", metavar="DIR", help="write output images (PNG), draws.csv, listings, a Chrome/Perfetto trace of the GPU steps")
    u.add_argument("--json", action="store_true", help="print one JSON object")
    u.add_argument("--listing", action="store_true", help="print the scheduled shader listings")
    u.add_argument("--level", choices=LEVELS, default=MAIN_LEVEL, help="fidelity level")
    u.set_defaults(func=_cmd_run)

    ls = sub.add_parser("list", help="techniques, machines, parameters and defaults")
    ls.add_argument("techniques", nargs="*", metavar="TECHNIQUE",
                    help="list only these techniques: names or technique files (default: every registered one)")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(func=_cmd_list)

    g = sub.add_parser("render", help="rasterize a scene into a G-buffer and write it as PNGs and JSON")
    g.add_argument("scene", help=f"built-in scene name ({', '.join(_builtin_scenes())}) or a scene TOML file")
    g.add_argument("--out", metavar="DIR", required=True, help="write the G-buffer images and JSON here")
    g.add_argument("--width", type=int, help="override the scene camera's width in pixels")
    g.add_argument("--height", type=int, help="override the scene camera's height in pixels")
    g.set_defaults(func=_cmd_render)

    c = sub.add_parser("calibrate", help="refit the fitted machine constants on their rows")
    c.add_argument("--write", action="store_true", help="write the values into the machine files")
    c.add_argument("--level", choices=LEVELS, default=MAIN_LEVEL)
    c.set_defaults(func=_cmd_calibrate)

    w = sub.add_parser("sweep", help="run a parameter sweep from a TOML spec, resumable")
    w.add_argument("spec", help="a sweep spec TOML file, or a built-in spec name (ssao_blur_grid, ...)")
    w.add_argument("--out", metavar="RESULTS", help="results .csv or .parquet (default: NAME.csv); "
                   "points already in it are skipped")
    w.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the CPUs)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at ADDRESS instead")
    w.add_argument("--no-progress", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)

    pl = sub.add_parser("plot", help="plot a sweep's results column against a parameter (PNG)")
    pl.add_argument("results", help="a sweep results .csv or .parquet")
    pl.add_argument("--x", required=True, metavar="PARAM", help="parameter on the x axis")
    pl.add_argument("--y", default="total_ms", metavar="COLUMN", help="results column (default total_ms)")
    pl.add_argument("--hue", metavar="PARAM", help="one line (colour) per value of this parameter")
    pl.add_argument("--where", action="append", metavar="COLUMN=VALUE", help="keep only these points")
    pl.add_argument("--out", required=True, metavar="PNG", help="the PNG to write")
    pl.set_defaults(func=_cmd_plot)

    x = sub.add_parser("extremes", help="every technique at its parameters' ends and stiff cases: "
                       "NaN, inf, crashes, refusals and conditioning; exit 1 on NaN, inf or crash")
    x.add_argument("techniques", nargs="*", metavar="TECHNIQUE",
                   help="names or technique files (default: every registered one)")
    x.add_argument("--machine", metavar="M", help="x360, ps3 or a machine TOML file (default: both)")
    x.add_argument("--out", metavar="DIR", help="write extremes.csv and a heat map per technique")
    x.add_argument("--quick", action="store_true", help="the reduced grid CI runs")
    x.set_defaults(func=_cmd_extremes)
    return p


class _OutputFailed(Exception):
    """Writing the command's output to stdout failed (a full disk, an I/O error)."""


class _Stdout:
    """``sys.stdout`` while a command runs: its own writes and flushes, except that an
    ``OSError`` other than a broken pipe is raised as ``_OutputFailed``, so that ``main`` tells
    a failed output from any other error."""

    def __init__(self, stream):
        self._stream = stream

    def __getattr__(self, name):
        return getattr(self._stream, name)

    def write(self, text: str) -> int:
        with _output_failures():
            return self._stream.write(text)

    def flush(self) -> None:
        with _output_failures():
            self._stream.flush()


@contextmanager
def _output_failures():
    try:
        yield
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise _OutputFailed(exc.strerror or str(exc)) from None


def _drop_stdout(stream) -> None:
    """Point ``stream``'s descriptor at the null device, so that the flush at the interpreter's
    exit of what it still buffers cannot fail a second time (as Python's documentation of
    SIGPIPE advises)."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def main(argv: list[str] | None = None) -> int:
    stdout = sys.stdout
    sys.stdout = _Stdout(stdout)
    try:
        return _main(argv, stdout)
    finally:
        sys.stdout = stdout


def _main(argv: list[str] | None, stdout) -> int:
    try:
        with interrupt.sigterm_as_interrupt():
            args = build_parser().parse_args(argv)
            with outdir.session():
                status = args.func(args)
            sys.stdout.flush()  # here, so that a failed output is reported, not left to the exit
        return status
    except GpusimError as exc:
        print(f"gpusim: {str(exc).splitlines()[0] if str(exc) else 'bad input'}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _OutputFailed as exc:
        _drop_stdout(stdout)
        print(f"gpusim: cannot write the output: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except interrupt.Terminated:
        print("gpusim: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("gpusim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _drop_stdout(stdout)
        return 0


if __name__ == "__main__":
    sys.exit(main())
