"""``run_sweep``: expand a spec, skip the points a results file already holds, run the rest on a
backend, store each row as it arrives, and return every point as a DataFrame."""
from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from gpusim.errors import GpusimError
from gpusim.sweep.spec import SweepSpec, expand, load_spec
from gpusim.sweep.store import FileStore, MemoryStore


def _machines(spec: SweepSpec, points) -> dict:
    """The resolved machine of every (machine, overrides) pair the points use."""
    from gpusim.machines import load_machine

    out = {}
    for p in points:
        k = (p.machine, p.machine_set)
        if k not in out:
            out[k] = load_machine(p.machine, dict(p.machine_set))
    return out


def sweep_meta(spec: SweepSpec) -> dict:
    """What is written beside the results: the spec's fingerprint and the machine configs."""
    import hashlib
    import json

    import gpusim
    from gpusim.machines import load_machine

    machines = {m: load_machine(m, dict(spec.machine_set)).resolved() for m in spec.machines}
    scenes = {}  # a scene file edited between runs makes a different sweep
    for axis in spec.axes:
        if axis.name == "scene":
            for v in axis.values:
                if Path(str(v)).is_file():
                    scenes[str(v)] = hashlib.sha256(Path(str(v)).read_bytes()).hexdigest()
    if Path(spec.technique).is_absolute() and Path(spec.technique).is_file():  # and an edited technique file
        scenes[spec.technique] = hashlib.sha256(Path(spec.technique).read_bytes()).hexdigest()
    version = getattr(gpusim, "__version__", "")
    text = spec.to_toml() + json.dumps([machines, scenes, version], sort_keys=True)
    return {"gpusim_version": getattr(gpusim, "__version__", ""), "name": spec.name,
            "technique": spec.technique, "points": spec.size,
            "fingerprint": hashlib.sha256(text.encode()).hexdigest()[:20], "machines": machines}


def run_sweep(spec: str | Path | dict | SweepSpec, out: str | Path | None = None, *,
              workers: int | None = None, scheduler: str | None = None,
              progress: bool = False, connect_timeout_s: float = 5.0) -> pd.DataFrame:
    """Run a sweep and return one row per point (in point order).

    ``spec``: a spec file, a built-in spec name, a parsed TOML dict, or a ``SweepSpec``.
    ``out``: a ``.csv`` or ``.parquet`` results file; points already in it are not run again.
    ``workers``: local processes (default: the CPUs this process may use; 1 runs in-process).
    ``scheduler``: a Dask scheduler address (``tcp://host:8786``) to run on instead.
    ``df.attrs`` says how many points were already in ``out`` and how many ran now.

    A script that runs a sweep on a pool must call this under ``if __name__ == "__main__":``:
    each pool worker runs the script again as it starts. Without the guard the workers stop and
    this raises one line saying so.
    """
    from tqdm import tqdm

    from gpusim.sweep import backends

    backends.stop_if_a_worker_is_starting()  # an unguarded script, run again by a worker
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    if workers is not None and workers < 1:
        raise GpusimError(f"--workers must be at least 1, got {workers}")
    points = expand(spec)
    machines = _machines(spec, points)
    client = backends.connect(scheduler, connect_timeout_s) if scheduler else None  # before any file
    try:
        store = FileStore(out, spec.to_toml(), sweep_meta(spec)) if out else MemoryStore()
    except BaseException:
        if client is not None:
            client.close()
        raise
    keys = {p.key for p in points}
    todo = [p for p in points if p.key not in store.done]
    tasks = ((p, machines[(p.machine, p.machine_set)]) for p in todo)
    if client is not None:
        rows = backends.run_dask(tasks, client)
    else:
        n = min(workers or backends.default_workers(), max(1, len(todo)))
        _check_memory(todo, n)
        rows = backends.run_serial(tasks) if n == 1 else backends.run_pool(tasks, n)
    bar = tqdm(total=len(points), initial=len(points) - len(todo), unit="pt", desc=spec.name,
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    try:
        for row in rows:
            try:
                store.append(row)
            except OSError as exc:
                raise GpusimError(f"cannot write results to {out}: {exc.strerror or exc}") from None
            bar.update(1)
    finally:
        rows.close()
        bar.close()
        store.close()
    df = store.frame()
    if not df.empty:
        df = df[df["key"].isin(keys)].reset_index(drop=True)
    df.attrs.update({"points": len(points), "already_done": len(points) - len(todo),
                     "run_now": len(todo), "results": str(out) if out else None})
    return df


def _check_memory(todo, workers: int) -> None:
    """Refuse, before any point runs, a sweep whose largest point (by its technique's estimate,
    ``gpusim.budget``) times the local workers running at once exceeds the memory available."""
    from gpusim import budget, technique
    from gpusim.params import make_params

    largest = None
    for p in todo:
        tech = technique.get(p.technique)
        est = budget.estimate(tech, make_params(tech.Params, dict(p.params)))
        if est is not None and (largest is None or est.peak_bytes > largest[1].peak_bytes):
            largest = (tech, est, p)
    if largest is not None:
        tech, _, p = largest
        budget.check(tech, make_params(tech.Params, dict(p.params)), copies=workers)
