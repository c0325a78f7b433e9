"""Shared timing helpers of the benchmark scripts.

``best_of`` times one function. ``interleaved`` times several round-robin (a, b, a, b, ...), so
that a spell of load on the machine falls on every one of them rather than on one side of a
ratio; ``ratio_line`` prints a measured figure beside its reference and the ratio of their best
times, or withholds the ratio when the reference's own spread says the machine was busy:

- the spread of a figure is ``(median - best) / best`` over its runs;
- a ratio is printed only when the reference ran at least ``MIN_RUNS`` times and its spread is
  at most ``BUSY_SPREAD`` (0.25: the median run a quarter slower than the best). A numpy or scipy
  reference does the same work every run, so a wider spread is the machine's doing (another
  process on a core, a frequency change), and a ratio taken then says more about the load than
  about gpusim. The figures are printed either way, with the reason the ratio is withheld.
"""
from __future__ import annotations

import statistics
import sys
import time
from typing import Callable

BUSY_SPREAD = 0.25
MIN_RUNS = 3


def best_of(fn, repeat: int) -> tuple[float, float]:
    """(best, median) wall time in seconds of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def _batch(fn: Callable[[], object], min_s: float) -> int:
    """How many calls of ``fn`` make one timed sample of at least ``min_s`` seconds (a
    sub-millisecond reference is timed as the mean of a batch, so that one sample is not one
    timer tick or one cache miss)."""
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-7)
    return max(1, int(min_s / once) + 1) if once < min_s else 1


def interleaved(fns: dict[str, Callable[[], object]], repeat: int,
                min_s: float = 0.02) -> dict[str, list[float]]:
    """Seconds per call of each function of ``fns``, ``repeat`` samples each, taken round-robin:
    one sample of each in turn, ``repeat`` rounds. A function faster than ``min_s`` is sampled as
    the mean of a batch of calls lasting about ``min_s`` (the batch size fixed once, before the
    rounds). Every function is called once beforehand (caches, first-call compilation)."""
    sizes = {name: _batch(fn, min_s) for name, fn in fns.items()}
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            n = sizes[name]
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            times[name].append((time.perf_counter() - t0) / n)
    return times


def spread(times: list[float]) -> float:
    """``(median - best) / best`` of a figure's runs: 0 when every run took the same time."""
    best = min(times)
    return (statistics.median(times) - best) / best


def withheld(ref_times: list[float]) -> str | None:
    """Why a ratio to a reference timed ``ref_times`` must not be printed, or None."""
    if len(ref_times) < MIN_RUNS:
        return f"the reference ran {len(ref_times)} time(s), fewer than {MIN_RUNS}: its spread cannot be judged"
    s = spread(ref_times)
    if s > BUSY_SPREAD:
        return (f"the reference's spread (median - best) / best is {100 * s:.0f}% > "
                f"{100 * BUSY_SPREAD:.0f}%: the machine was busy")
    return None


def ratio_line(name: str, ours: list[float], ref_name: str, ref: list[float]) -> str:
    """One figure beside its reference, best of each and their spreads, then the ratio of the best
    times, or the ratio withheld and why (``withheld``)."""
    text = (f"{name:44s} {min(ours) * 1e3:10.2f} ms (spread {100 * spread(ours):3.0f}%)   "
            f"{ref_name:28s} {min(ref) * 1e3:9.3f} ms (spread {100 * spread(ref):3.0f}%)")
    why = withheld(ref)
    if why is None:
        return text + f"   x{min(ours) / min(ref):8.1f}"
    return text + f"\n    ratio withheld: {why}"


_LAUNCH = """
import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.executable if sys.argv[1] == "-" else sys.argv[1], [sys.executable, *sys.argv[2:]])
_, status, usage = os.wait4(pid, 0)
sys.stderr.write(f"\\nMAXRSS_KB {usage.ru_maxrss}\\n")
sys.exit(os.waitstatus_to_exitcode(status))
"""


def process(args: list[str], env: dict | None = None) -> tuple[float, float, int, str]:
    """``python args...`` run as a fresh process: (wall seconds, peak resident MB, exit status,
    its stderr). The peak is the kernel's ``ru_maxrss`` of that process (with the children it
    waited for), measured through a small launcher that forks it: a process spawned straight
    from this one would report at least this process's own resident size, which Linux carries
    into the child's high-water mark across ``exec``."""
    t0 = time.perf_counter()
    import subprocess  # here: the timing helpers above load nothing beyond the standard timers

    done = subprocess.run([sys.executable, "-S", "-c", _LAUNCH, "-", *args], env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    err, _, tail = done.stderr.rpartition("\nMAXRSS_KB ")
    return wall, int(tail.split()[0]) / 1024 if tail else float("nan"), done.returncode, err
