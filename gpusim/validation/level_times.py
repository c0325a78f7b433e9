"""Each fidelity level's rows timed end to end, every level in a process of its own
(``gpusim.validation.level_run``): what ``gpusim reproduce --levels`` prints and the report's
error-against-run-time table reads. A module apart from the driver (``reproduce``) so that the
command that only starts and times the levels' processes imports none of the costing itself:
its own start-up is not added to the one level it runs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from gpusim.cost.levels import LEVELS, check_level
from gpusim.errors import GpusimError
from gpusim.records.rows import LevelRun, RowResult


def parse_levels(text: str) -> list[str]:
    """``all`` or a comma-separated list of fidelity levels, in the ladder's order."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise GpusimError("--levels: expected 'all' or a comma-separated list of levels")
    if names == ["all"]:
        return list(LEVELS)
    for n in names:
        check_level(n)
    return [lv for lv in LEVELS if lv in names]


def timed_levels(levels: list[str]) -> dict[str, LevelRun]:
    """Each level's rows and the wall time it took end to end, evaluation included.

    Each level runs in a process of its own (``gpusim.validation.level_run``), one after the
    other, timed from its start to its last row: what ``gpusim reproduce --level LEVEL --json``
    costs a user, start-up, imports and the kernels it loads included. So no level reuses what
    another computed or loaded (evaluations, scenes, line counts, compiled kernels: in one
    process the level after ``vector`` would find them all there), a level that reads no pixel
    pays for none (``costing.evaluation_for``), and each level's memory goes with its process.
    One level asked of a process that has predicted nothing yet (``gpusim reproduce --levels
    roofline``) runs in that process, timed from the process's own start where the system says
    when that was (``process_age_s``): it is already a process of its own.
    """
    for lv in levels:
        check_level(lv)
    if len(levels) == 1 and "gpusim.validation.reproduce" not in sys.modules:
        age_s = process_age_s()
        if age_s is not None:
            return {levels[0]: _here(levels[0], time.perf_counter() - age_s)}
    rows: dict[str, list[RowResult]] = {}
    run_s: dict[str, float] = {}
    for lv in levels:
        t0 = time.perf_counter()
        rows[lv] = rows_in_own_process(lv)
        run_s[lv] = time.perf_counter() - t0
    return {lv: LevelRun(lv, rows[lv], run_s[lv]) for lv in levels}


def _here(level: str, started: float) -> LevelRun:
    """``level``'s rows predicted in this process (``level_run.level_rows``), timed from
    ``started`` (a ``perf_counter`` reading)."""
    from gpusim.validation.level_run import level_rows  # heavy: the costing and techniques

    rows = level_rows(level)
    return LevelRun(level, rows, time.perf_counter() - started)


def process_age_s() -> float | None:
    """Seconds since this process started, from the kernel's record of its start (Linux's
    ``/proc/self/stat``, to the clock tick); None where there is no such record."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        start_s = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: ticks from boot to start
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - start_s)
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def rows_in_own_process(level: str) -> list[RowResult]:
    """``predict_rows(level)`` run by ``python -m gpusim.validation.level_run`` on this
    interpreter and this checkout, its rows read back; a run that fails is one line."""
    root = str(Path(__file__).resolve().parents[2])  # the checkout: gpusim and passes
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (root, os.environ.get("PYTHONPATH", "")) if p)}
    done = subprocess.run([sys.executable, "-m", "gpusim.validation.level_run", level],
                          capture_output=True, text=True, env=env)
    if done.returncode != 0:
        lines = [ln for ln in done.stderr.splitlines() if ln.strip()] or [f"status {done.returncode}"]
        raise GpusimError(f"the {level} level's run failed: {lines[-1].removeprefix('gpusim: ')}")
    out = []
    for d in json.loads(done.stdout):
        if isinstance(d["published"], list):
            d["published"] = tuple(d["published"])
        out.append(RowResult(**d))
    return out
