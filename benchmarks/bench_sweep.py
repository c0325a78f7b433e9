"""Speed of sweeps: ``python benchmarks/bench_sweep.py`` prints points per second.

The same sweep (default: the 100-point ``ssao_blur`` sample of variant x width x height at the
``vector`` level, small buffers) run in-process, on the local process pool (``--workers``), and
on a Dask ``LocalCluster`` of as many worker processes on loopback; each into a fresh CSV file,
wall time including pool or cluster start-up, and the sum of the points' own simulation time
(``sim_s``). Also the time a rerun takes to find every point already done.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from gpusim.sweep import run_sweep
from gpusim.sweep.backends import default_workers

SPEC = {"name": "bench", "technique": "ssao_blur", "machine": "x360", "level": "vector",
        "mode": "random", "samples": 100, "seed": 5,
        "params": {"variant": ["gauss9_point", "gauss9_bilinear_r8", "gauss9_bilinear_argb"],
                   "width": {"start": 32, "stop": 320, "step": 32},
                   "height": {"start": 18, "stop": 180, "step": 18}}}


def timed(label: str, out: Path, **kw) -> None:
    t0 = time.perf_counter()
    df = run_sweep(kw.pop("spec"), out, **kw)
    wall = time.perf_counter() - t0
    print(f"{label:32s} {len(df):4d} points in {wall:6.2f} s: {len(df) / wall:6.1f} points/s "
          f"(sum of sim_s {df['sim_s'].sum():.2f} s, {int((df['status'] != 'ok').sum())} failed)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", help="a sweep spec file or built-in name (default: the 100-point blur)")
    ap.add_argument("--workers", type=int, default=default_workers())
    args = ap.parse_args()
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
