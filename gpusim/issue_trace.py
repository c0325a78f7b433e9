"""What the ``cycle`` level's issue simulation did, clause by clause, as a Chrome trace for Perfetto.

Within ``with record_issue() as rec:`` every Xenos draw costed at the ``cycle`` level also logs
the clauses its event-driven issue ran (``units.issue.xenos_issue_log``), until ``max_events``
clauses are logged in all; the simulated costs are the same with or without the recorder. The
trace has one process per draw and one track per SIMD's ALU and for the shared texture unit:
each slice is one vector's ALU or fetch clause, so the gaps on a SIMD are fetch latency that its
resident vectors could not cover. RSX draws are not logged (their quads are costed in bulk).
"""
from __future__ import annotations

import contextlib
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpusim.trace_json import Trace
from gpusim.units.issue import TICKS_PER_CLK

MAX_EVENTS = 100_000


@dataclass(frozen=True)
class DrawIssue:
    """The logged clauses of one draw: rows of ``units.issue.LOG_FIELDS``."""

    name: str
    machine: str
    clock_hz: float
    simds: int
    log: np.ndarray
    is_fetch: tuple[bool, ...]  # per clause position of a vector's program
    clauses_run: int  # in the whole draw; more than len(log) when the log was cut short


@dataclass
class IssueRecorder:
    max_events: int = MAX_EVENTS
    draws: list[DrawIssue] = field(default_factory=list)

    def room(self) -> int:
        return self.max_events - sum(len(d.log) for d in self.draws)


_ACTIVE: ContextVar[IssueRecorder | None] = ContextVar("issue_recorder", default=None)


def active() -> IssueRecorder | None:
    """The recorder of the enclosing ``record_issue``, if it still has room."""
    rec = _ACTIVE.get()
    return rec if rec is not None and rec.room() > 0 else None


@contextlib.contextmanager
def record_issue(max_events: int = MAX_EVENTS):
    rec = IssueRecorder(max_events)
    token = _ACTIVE.set(rec)
    try:
        yield rec
    finally:
        _ACTIVE.reset(token)


def _trace(rec: IssueRecorder) -> Trace:
    """The recorder's clauses as trace events (``gpusim.trace_json``): a process per draw, in
    the order they were costed, a track per SIMD's ALU and one for the texture unit."""
    t = Trace(other={"ticks_per_clk": TICKS_PER_CLK, "max_events": rec.max_events,
                     "draws": [{"name": d.name, "clauses_logged": len(d.log),
                                "clauses_run": d.clauses_run} for d in rec.draws]})
    for pid, d in enumerate(rec.draws, start=1):
        us_per_tick = 1e6 / (d.clock_hz * TICKS_PER_CLK)
        t.process(pid, f"{d.name} ({d.machine}, cycle)", sort_index=pid)
        for unit in range(d.simds + 1):
            t.thread(pid, unit + 1, "texture unit" if unit == d.simds else f"SIMD {unit} ALU")
        for vector, unit, pos, start, end in d.log.tolist():
            fetch = d.is_fetch[pos]
            t.slice(pid, unit + 1, f"{'fetch' if fetch else 'ALU'} clause {pos}",
                    start * us_per_tick, (end - start) * us_per_tick,
                    cat="fetch" if fetch else "alu",
                    args={"vector": vector, "position": pos, "start_tick": start, "end_tick": end})
    return t


def chrome_trace(rec: IssueRecorder) -> dict:
    """The clause log as a Chrome trace-event document (``{"traceEvents": [...], ...}``)."""
    return _trace(rec).document()


def write_issue_trace(rec: IssueRecorder, path: Path) -> None:
    _trace(rec).write(path)
