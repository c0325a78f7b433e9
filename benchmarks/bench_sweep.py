"""Speed of sweeps: ``python benchmarks/bench_sweep.py`` prints points per second.

``--cli SPEC``: instead, ``gpusim sweep SPEC --workers N`` as a fresh process (this checkout's
code), end to end: points a minute, the figure of issue 32's target (``cli_sweep``, which
``bench_levels.py`` also prints).

The same sweep (default: the 100-point ``ssao_blur`` sample of variant x width x height at the
``vector`` level, small buffers) run in-process, on the local process pool (``--workers``), and
on a Dask ``LocalCluster`` of as many worker processes on loopback; each into a fresh CSV file,
wall time including pool or cluster start-up, and the sum of the points' own simulation time
(``sim_s``). Also the time a rerun takes to find every point already done.

``--memory``: what a sweep holds for each point, the figure ``gpusim.sweep.driver.POINT_BYTES``
is read from. Sweeps of growing size run in fresh processes, each point's row a copy of one real
row of the technique (its columns: the widest built-in row by default) under the point's own
parameters, so that only the sweep's bookkeeping is measured: the keys, the rows kept, the
results file rewritten from them at the end, the returned DataFrame. Peak resident memory
(``ru_maxrss``) against the points, least-squares line. fsync is skipped (it costs time, not
memory).
"""
from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from timing import process  # benchmarks/timing.py
from gpusim.sweep import run_sweep
from gpusim.sweep.backends import default_workers

SPEC = {"name": "bench", "technique": "ssao_blur", "machine": "x360", "level": "vector",
        "mode": "random", "samples": 100, "seed": 5,
        "params": {"variant": ["gauss9_point", "gauss9_bilinear_r8", "gauss9_bilinear_argb"],
                   "width": {"start": 32, "stop": 320, "step": 32},
                   "height": {"start": 18, "stop": 180, "step": 18}}}


CHECKOUT = Path(__file__).resolve().parents[1]


def checkout_env() -> dict:
    """The environment that makes ``python -m gpusim.cli`` run this checkout's code."""
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": str(CHECKOUT) + (os.pathsep + path if path else "")}


def cli_sweep(spec: str, workers: int, out: Path) -> tuple[int, int, float, int]:
    """``gpusim sweep spec --workers N --out out`` run as a fresh process into a new results
    file: (points, failed points, wall seconds, peak resident MB of the largest of the process
    and its workers, ``timing.process``)."""
    args = ["-m", "gpusim.cli", "sweep", spec, "--workers", str(workers), "--out", str(out), "--no-progress"]
    wall, peak_mb, code, err = process(args, checkout_env())
    if code != 0:
        raise SystemExit(f"gpusim {' '.join(args[2:])} failed ({code}): {err[-500:]}")
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    return len(rows), sum(r.get("status") != "ok" for r in rows), wall, peak_mb


def timed(label: str, out: Path, **kw) -> None:
    t0 = time.perf_counter()
    df = run_sweep(kw.pop("spec"), out, **kw)
    wall = time.perf_counter() - t0
    print(f"{label:32s} {len(df):4d} points in {wall:6.2f} s: {len(df) / wall:6.1f} points/s "
          f"(sum of sim_s {df['sim_s'].sum():.2f} s, {int((df['status'] != 'ok').sum())} failed)")


MEMORY_SWEEP = """
import os, resource, sys
from gpusim.machines import load_machine
from gpusim.sweep import backends, run_sweep
from gpusim.sweep.run import point_head, run_point
from gpusim.sweep.spec import expand, load_spec

technique, points, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
doc = {"technique": technique, "machine": "x360", "level": "analytic", "params": {"height": [36]}}
spec = load_spec({**doc, "params": {"width": {"start": 16, "stop": 15 + points // 200},
                                    "height": {"start": 16, "stop": 215}}})  # points: 200 a width
row = run_point(expand(load_spec({**doc, "params": {"width": [64], "height": [36]}}))[0],
                load_machine("x360"))
backends.run_point = lambda point, machine: {**row, **point_head(point)}
os.fsync = lambda fd: None
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
df = run_sweep(spec, out if out != "-" else None, workers=1)
assert len(df) == points and (df["status"] == "ok").all()
print(before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, len(df.columns))
"""


def memory(technique: str, sizes: tuple[int, ...]) -> None:
    """Peak resident bytes a sweep holds per point, into CSV, Parquet and no file."""
    print(f"{technique}: peak resident MB of a sweep against its points (rows copied from one real row)")
    with tempfile.TemporaryDirectory() as d:
        for fmt in ("csv", "parquet", "-"):
            mb = []
            for n in sizes:
                out = "-" if fmt == "-" else str(Path(d) / f"m{n}.{fmt}")
                got = subprocess.run([sys.executable, "-c", MEMORY_SWEEP, technique, str(n), out],
                                     capture_output=True, text=True, check=True).stdout.split()
                before, peak, cols = int(got[0]), int(got[1]), int(got[2])
                mb.append(peak / 1024)
                print(f"  {fmt:8s} {n:7d} points, {cols} columns: {peak / 1024:7.0f} MB peak "
                      f"({before / 1024:.0f} MB before the sweep)", flush=True)
            per_point, base = np.polyfit(sizes, mb, 1)
            print(f"  {fmt:8s} fit: base {base:.0f} MB + {per_point * 2 ** 20:.0f} bytes/point")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", help="a sweep spec file or built-in name (default: the 100-point blur)")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--memory", action="store_true", help="bytes a sweep holds per point (see above)")
    ap.add_argument("--technique", default="reverse_hiz", help="with --memory: whose row is copied")
    ap.add_argument("--cli", metavar="SPEC", help="time `gpusim sweep SPEC` as a fresh process instead")
    args = ap.parse_args()
    if args.memory:
        memory(args.technique, (20_000, 40_000, 80_000))
        return
    if args.cli:
        with tempfile.TemporaryDirectory() as d:
            n, failed, wall, _ = cli_sweep(args.cli, args.workers, Path(d) / "cli.csv")
        print(f"gpusim sweep {args.cli} --workers {args.workers}: {n} points ({failed} failed) in "
              f"{wall:.2f} s: {60 * n / wall:.0f} points a minute")
        return
    spec = args.spec or SPEC
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        timed("in-process (workers=1)", d / "serial.csv", spec=spec, workers=1)
        timed(f"process pool (workers={args.workers})", d / "pool.csv", spec=spec,
              workers=args.workers)
        t0 = time.perf_counter()
        run_sweep(spec, d / "pool.csv", workers=args.workers)
        print(f"{'rerun, every point done':32s} {time.perf_counter() - t0:6.2f} s")
        try:
            from dask.distributed import LocalCluster
        except ImportError:
            print("dask not installed: pip install 'gpusim[dask]' for the LocalCluster figure")
            return
        t0 = time.perf_counter()
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None) as cluster:
            start = time.perf_counter() - t0
            timed(f"dask LocalCluster ({args.workers} procs)", d / "dask.csv", spec=spec,
                  scheduler=cluster.scheduler_address)
        print(f"{'  (cluster start-up, not counted)':32s} {start:6.2f} s")


if __name__ == "__main__":
    main()
