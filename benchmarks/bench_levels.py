"""The whole-command figures issue 32's targets name, each beside its target:
``python benchmarks/bench_levels.py [--repeat N] [--skip NAME ...]``.

Every figure is a fresh process of this checkout's code (``python -m gpusim.cli`` with the
checkout first on ``PYTHONPATH``), timed from spawn to exit, its peak resident memory the
kernel's ``ru_maxrss`` of that process (``timing.process``: the largest of it and the children
it waited for, not their sum; the wall time includes the launcher's own start, some 20 ms):

- ``reproduce``: ``gpusim reproduce --json`` (target: at most 5 s and 600 MB);
- ``roofline``: ``gpusim reproduce --levels roofline --json``, end to end (target: under 1 s);
- ``tiled1000``, ``tiled10000``: ``gpusim run tiled_deferred --machine x360 --set
  extra_lights=N`` (targets: at most 1.5 s and 4 s);
- ``sweep``: ``gpusim sweep ssao_blur_grid --workers 2`` into a new results file
  (``bench_sweep.cli_sweep``; target: at least 600 points a minute);
- ``help``: ``gpusim --help`` (the start-up floor: well under 0.3 s).

Each command is run once first (the numba caches, the page cache), then ``--repeat`` times; the
best is set against the target. These are seconds on this machine, not ratios: when a figure's
own spread, ``(median - best) / best``, exceeds ``timing.BUSY_SPREAD`` the line says the machine
was busy and the figure is not a fair reading of the target. The load average is printed first.
"""
from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from bench_sweep import checkout_env, cli_sweep  # benchmarks/bench_sweep.py
from timing import BUSY_SPREAD, process, spread  # benchmarks/timing.py

COMMANDS = {  # name -> (arguments, target seconds, target peak MB or None)
    "help": (["--help"], 0.3, None),
    "reproduce": (["reproduce", "--json"], 5.0, 600),
    "roofline": (["reproduce", "--levels", "roofline", "--json"], 1.0, None),
    "tiled1000": (["run", "tiled_deferred", "--machine", "x360", "--set", "extra_lights=1000"], 1.5, None),
    "tiled10000": (["run", "tiled_deferred", "--machine", "x360", "--set", "extra_lights=10000"], 4.0, None),
}
SWEEP = ("ssao_blur_grid", 2, 600.0)  # spec, workers, target points a minute


def timed_process(args: list[str]) -> tuple[float, float]:
    """(wall seconds, peak resident MB) of ``gpusim args`` as a fresh process (``timing.process``)."""
    wall, peak_mb, code, err = process(["-m", "gpusim.cli", *args], checkout_env())
    if code != 0:
        raise SystemExit(f"gpusim {' '.join(args)} failed ({code}): {err[-500:]}")
    return wall, peak_mb


def busy_note(times: list[float]) -> str:
    s = spread(times)
    if len(times) >= 3 and s > BUSY_SPREAD:
        return f"\n    spread {100 * s:.0f}% > {100 * BUSY_SPREAD:.0f}%: the machine was busy, not a fair reading of the target"
    return f" (spread {100 * s:.0f}%)"


def command_figure(name: str, repeat: int) -> None:
    args, target_s, target_mb = COMMANDS[name]
    timed_process(args)  # warm: numba caches, page cache
    runs = [timed_process(args) for _ in range(repeat)]
    walls = [w for w, _ in runs]
    peak = max(m for _, m in runs)
    mem = f", peak {peak:.0f} MB" + (f" (target <= {target_mb} MB)" if target_mb else "")
    print(f"{'gpusim ' + ' '.join(args):70s} best {min(walls):7.2f} s (target <= {target_s:g} s)"
          f"{mem}{busy_note(walls)}", flush=True)


def sweep_figure(repeat: int) -> None:
    spec, workers, target = SWEEP
    rates = []
    with tempfile.TemporaryDirectory() as d:
        for k in range(repeat + 1):  # the first warms the caches
            n, failed, wall, _ = cli_sweep(spec, workers, Path(d) / f"s{k}.csv")
            if k:
                rates.append(60 * n / wall)
    per_point = [1 / r for r in rates]
    print(f"{f'gpusim sweep {spec} --workers {workers}':70s} best {max(rates):7.0f} points a minute "
          f"(target >= {target:g}; {n} points, {failed} failed){busy_note(per_point)}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of each command (after one warm run)")
    names = [*COMMANDS, "sweep"]
    ap.add_argument("--skip", nargs="*", default=[], choices=names, help="figures to leave out")
    ap.add_argument("--only", nargs="*", choices=names, help="only these figures")
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores, load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}: "
          "absolute seconds of this machine, fair only when it is otherwise idle", flush=True)
    for name in args.only or names:
        if name in args.skip:
            continue
        if name == "sweep":
            sweep_figure(args.repeat)
        else:
            command_figure(name, args.repeat)


if __name__ == "__main__":
    main()
