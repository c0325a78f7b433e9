"""What the memory of ``gpusim reproduce --json`` is held by: ``python benchmarks/bench_holders.py``.

The rows are predicted in this process as ``gpusim reproduce --json`` predicts them
(``predict_rows(keep_evaluations=False)``: a group of rows at a time, each group's evaluations
dropped after it by ``technique.forget``), and printed:

- each row's resident high-water mark while it ran (Linux: ``VmHWM`` after resetting it through
  ``/proc/self/clear_refs``), and the resident size after it and after each group's ``forget``;
- at the end of the group whose resident size was largest (before its ``forget``), a census of
  the numpy buffers alive, by the attribute that holds them (``DrawRun.fetch_coords``,
  ``GBuffer.albedo``, ...; one level into lists, tuples and dicts; a buffer counted once, at its
  first holder met), so that what a run keeps can be told from what the allocator keeps;
- with ``--gc``, after each group's ``forget`` a full garbage collection (``gc.collect``) and the
  resident size after it, and the types of the objects it freed at the largest group: what only
  reference cycles keep alive once the caches let go (a finished shader evaluation,
  ``EvalBackend``, refers to itself through the values it caches, ``Val.sh``, so the arrays it
  holds, the fetch coordinates among them, outlive it until a full collection).

numba's arrays are numpy arrays and are counted; the memory of compiled code, of Python objects
and freed blocks the allocator keeps are not, and make the rest of the resident size. Peaks
inside a row (a shader's temporaries) are seen only in its high-water mark: a profiler that
hooks the allocator (memray: ``memray run -m gpusim.cli reproduce --json``, then its
high-water-mark records) attributes those to their lines.
"""
from __future__ import annotations

import argparse
import collections
import gc
import os
import time

import numpy as np

import gpusim.validation.reproduce as reproduce
from gpusim.technique.registry import release_freed_memory
from gpusim.cost.levels import MAIN_LEVEL

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 2 ** 20


def hwm_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def reset_hwm() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:  # not Linux, or not allowed: the high-water marks are then the process's
        pass


def _owner(a: np.ndarray) -> np.ndarray:
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a


def census() -> tuple[collections.Counter, collections.Counter]:
    """Bytes and buffers of the live numpy arrays, by ``module.Class.attribute`` of their holder
    (``<tuple>``, ``<dict>``, ``<list>``: held only by a plain container)."""
    seen: set[int] = set()
    size, count = collections.Counter(), collections.Counter()

    def take(label: str, v, depth: int = 0) -> None:
        if isinstance(v, np.ndarray):
            o = _owner(v)
            if id(o) not in seen:
                seen.add(id(o))
                size[label] += o.nbytes
                count[label] += 1
        elif depth < 3 and isinstance(v, (list, tuple)):
            for x in v:
                take(label, x, depth + 1)
        elif depth < 3 and isinstance(v, dict):
            for x in v.values():
                take(label, x, depth + 1)

    objects = gc.get_objects()
    for o in objects:
        t = type(o)
        if t.__module__ == "builtins" or isinstance(o, type):
            continue
        d = getattr(o, "__dict__", None)
        items = list(d.items()) if isinstance(d, dict) else []
        items += [(s, getattr(o, s)) for s in getattr(t, "__slots__", ()) if hasattr(o, s)]
        for k, v in items:
            take(f"{t.__module__}.{t.__qualname__}.{k}", v)
    for o in objects:
        if isinstance(o, (list, tuple, dict)):
            for v in (o.values() if isinstance(o, dict) else o):
                if isinstance(v, np.ndarray):
                    take(f"<{type(o).__name__}>", v)
    return size, count


def show(title: str, size: collections.Counter, count: collections.Counter, top: int) -> None:
    print(f"{title}: numpy buffers {sum(size.values()) / 2 ** 20:.0f} MB")
    for k, v in size.most_common(top):
        print(f"  {v / 2 ** 20:8.1f} MB  {count[k]:5d} buffers  {k}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=12, help="holders printed")
    ap.add_argument("--gc", action="store_true", help="also the census after gc.collect()")
    args = ap.parse_args()
    rows, largest, cycles = [], [0.0, None, None], [0.0, None, None]
    predict, forget = reproduce._predict, reproduce.forget

    def timed_predict(rid, *a, **k):
        reset_hwm()
        t0 = time.perf_counter()
        out = predict(rid, *a, **k)
        rows.append(f"  {rid:58s} high-water {hwm_mb():6.0f} MB, after {rss_mb():6.0f} MB, "
                    f"{time.perf_counter() - t0:5.1f} s")
        return out

    def counted_forget(tech):
        now = rss_mb()
        if now > largest[0]:
            largest[:] = [now, tech.NAME, census()]
        forget(tech)
        before_gc = rss_mb()
        line = f"    forget {tech.NAME}: {before_gc:.0f} MB"
        if args.gc:
            gc.set_debug(gc.DEBUG_SAVEALL)  # the unreachable objects kept in gc.garbage, to be told
            freed = gc.collect()
            gc.set_debug(0)
            kinds = collections.Counter(type(o).__qualname__ for o in gc.garbage)
            gc.garbage.clear()
            gc.collect()  # and now freed
            release_freed_memory()
            after = rss_mb()
            line += f"; after gc.collect() ({freed} objects) {after:.0f} MB"
            if before_gc - after > cycles[0]:
                cycles[:] = [before_gc - after, tech.NAME, kinds]
        rows.append(line)

    reproduce._predict, reproduce.forget = timed_predict, counted_forget
    t0 = time.perf_counter()
    reproduce.predict_rows(MAIN_LEVEL, keep_evaluations=False)
    print(f"{len([r for r in rows if 'high-water' in r])} rows in {time.perf_counter() - t0:.1f} s, "
          f"resident now {rss_mb():.0f} MB")
    print("\n".join(rows))
    now, name, (size, count) = largest
    show(f"at the end of the largest group ({name}, {now:.0f} MB resident)", size, count, args.top)
    if cycles[1] is not None:
        kinds = ", ".join(f"{k} {n}" for k, n in cycles[2].most_common(args.top))
        print(f"the most a gc.collect() freed after a forget: {cycles[0]:.0f} MB ({cycles[1]}), "
              f"the objects by type: {kinds}")


if __name__ == "__main__":
    main()
