"""What a fidelity level asks of the units: one ``LevelPlan`` per level in each GPU's table.

A GPU's costing module (``gpusim.cost.xenos``, ``gpusim.cost.rsx``) reads the plan of the level
it is asked for instead of testing the level's name, so a new level is a new row in each table
and a new GPU is a new module with its table. The fields:

- ``counts``: ``"raw"`` ops and fetches of the trace at peak rates (a spreadsheet), or
  ``"scheduled"``: the machine's scheduled program (co-issue, clauses, unit pairing, GPRs).
- ``fetch_lines``: cost each fetch from the cache lines of its real coordinates per shaded
  vector (and texture traffic from the distinct lines), else at its format's rate with the
  footprint of the region its recorded coordinates sample as traffic.
- ``pixels``: the level reads what evaluating the draw's pixels gives (fetch coordinates, branch
  masks, a0 indices); without it the level's runs are traced only (``gpusim.draws.evaluation``)
  and every run, evaluated or not, is costed from its trace and coverage alone
  (``gpusim.cost.costing.as_costed``).
- ``issue``: ``"throughput"`` busy clocks per unit (with the occupancy's latency bound where
  the GPU has one and the counts are scheduled), or ``"simulated"``: the event-driven issue of
  ``units.issue``.

Dynamic branches (``sh.branch``): the raw counts (``roofline``) count every op of both sides
once, as a spreadsheet reading the source would, with no control instructions; ``analytic``
(scheduled, no pixels) every granule runs both sides, the scheduled control instructions
included; the levels with pixels (``vector`` on) cost each side per branch granule from the
evaluated condition masks (a granule runs a side when any of its pixels takes it, both when it
diverges: ``gpusim.cost.branch``).

A GPU with more to ask adds fields in a subclass of its own (``gpusim.cost.xenos.XenosPlan``:
waterfall, memory client caps, resolve set-up).
"""
from __future__ import annotations

from dataclasses import dataclass

from gpusim.errors import GpusimError
from gpusim.shader import ir

COUNTS = ("raw", "scheduled")
ISSUE = ("throughput", "simulated")


@dataclass(frozen=True)
class LevelPlan:
    """What one level asks of every GPU's units (see the module docstring for the fields)."""

    counts: str
    fetch_lines: bool
    issue: str
    pixels: bool

    def __post_init__(self):
        if self.counts not in COUNTS or self.issue not in ISSUE:
            raise GpusimError(f"level plan: counts {self.counts!r} (known: {', '.join(COUNTS)}), "
                              f"issue {self.issue!r} (known: {', '.join(ISSUE)})")
        if self.counts == "raw" and (self.fetch_lines or self.issue != "throughput"):
            raise GpusimError("level plan: raw counts have no program to find lines or issue on")
        if self.fetch_lines and not self.pixels:
            raise GpusimError("level plan: real cache lines need the evaluated fetch coordinates")

    @property
    def scheduled(self) -> bool:
        return self.counts == "scheduled"

    @property
    def simulated(self) -> bool:
        return self.issue == "simulated"


def raw_counts(trace: ir.Trace) -> tuple[int, int]:
    """(ALU ops, fetches) per pixel straight from the trace, loop bodies times their trips: the
    counts a spreadsheet would use (``sat``, ``abs``, ``scale`` and ``half`` are modifiers, not
    ops: ``ir.MODIFIERS``; a normalize and a divide count their arithmetic, ``ir.RAW_OPS``)."""
    alu = sum(trace.loop_trips(o.loop) * ir.RAW_OPS.get(o.opcode, 1) for o in trace.ops
              if o.is_alu and o.opcode not in ir.MODIFIERS)
    fetches = sum(trace.loop_trips(o.loop) for o in trace.fetches())
    return alu, fetches
