"""Xbox 360 GPU microbenchmarks as one technique (``microbench``, issue 31's table ``micro``).

Each ``case`` is one row of ``rows.toml``'s table ``micro`` built as the row's setup describes it
(``passes.microbench.cases``: target, formats, shader, its stated GPRs and the register split,
texture, quads, depth and Hi-Z state, number of draws); the details the source leaves out are
chosen there and said in each case. ``ROWS`` are the table's rows, each its case on x360;
``MICRO_CASES`` maps each case to its row id, and ``metric`` (``micro_us``) is the row's metric
(the batch time in microseconds; the draw-cost cases, per draw). The rows are training data:
the x360 constants that name them in ``fitted_on`` are fitted there.

The source (GitHub ``Pheeeeenom/xsdk``: ``docs/HARDWARE.md`` milestones M30, M31, M34, M36, M39;
``docs/scope/36-texel-rate.md``; ``docs/scope/39-gpu-draw-cost.md``; its probes' logs and sources)
gives the setups: the 1280x720 screen; the one-instruction fill shader; the blend mode; the depth
fills' state; the 256x256 A8R8G8B8 texture fetched 4 times at one texel a pixel, summed and
scaled; the declared 5, 12 and 17 GPRs and the 32, 64 and 112 pixel register splits; the
512x512 R16G16B16A16F mip-mapped texture at 1.41 texels a pixel; 64 mads a pixel; 8 and 16 hidden
quads under LESS over a clear to 1; the 160x90 grid of 28,800 8-px triangles and its indices;
the 24-vertex, 36-index cube and the (2,500 - 500) / 2,000 per-draw difference. The values are
the rows'. Figures of the source left out: the texel rates past 16 a clock under a 112 split
(16.76 at 5 GPRs, 17.01 at 12, which the source leaves unexplained and no unit here can run
past its 16 filtered texels a clock); the runs of 12 GPRs at a 64 split disagree (12.69 and
14.09 texels a clock): the row is their range; the 4-quad Hi-Z run (124-126 us) is not a row.

The register split is the row's: a case that states one runs on the machine it is given with
``gpr_ps`` set to it (``Machine.with_values``), on a machine that has the constant (x360). On
ps3 the cases run as they are (no split: RSX has no unified register pool); the resolves are
x360 only (RSX has no EDRAM).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

from gpusim.draws import evaluation
from gpusim.errors import GpusimError
from gpusim.graph.execute import run_graph
from gpusim.machines import Machine
from gpusim.records.frame import FrameResult
from gpusim.records.rows import Row
from gpusim.technique.budget import MemoryEstimate, frame_estimate
from passes.microbench import cases

NAME = "microbench"
REPORT_SECTION = "passes.microbench.report:section"  # its section of the reproduction report
MICRO_CASES: dict[str, str] = {name: case.row for name, case in cases.CASES.items()}
"""Each case's row id in the table ``micro``."""
PER_DRAW = ("draw_small", "draw_small_constants")
"""The cases whose metric is a draw's time: (t(2,500 draws) - t(500)) / 2,000."""
ROWS: list[Row] = [Row(rid, {"case": name}, "x360", "us_per_draw" if name in PER_DRAW else "us")
                   for name, rid in MICRO_CASES.items()]


@dataclass(frozen=True)
class Params:
    case: str = field(default="fill_constant",
                      metadata={"choices": tuple(cases.CASES), "doc": "the micro row's setup"})


EXTREMES = {"tex4_trilinear": {"case": "tex4_trilinear_64bpp"},
            "hiz_reject_16quads": {"case": "hiz_reject_16quads"}}
"""Its own extreme points for ``gpusim extremes``: the largest texture and the most draws."""


def peak_bytes(p: Params) -> MemoryEstimate:
    """The 720p screen at 400 bytes a pixel (the 64-mad quads' per-pixel values dominate)."""
    return frame_estimate(cases.W, cases.H, 400)


def case_machine(case: cases.Case, machine: Machine) -> Machine:
    """``machine`` with the row's register split (``gpr_ps``) where the case states one and the
    machine has the constant; else ``machine``."""
    if case.gpr_ps is None or "gpr_ps" not in machine.constants:
        return machine
    return machine.with_values({"gpr_ps": case.gpr_ps}, f"the micro row's split ({case.row})")


def run(p: Params, machine: Machine, level: str, listener=None) -> FrameResult:
    case = cases.CASES[p.case]
    if p.case.startswith("resolve") and not machine.has_edram:
        raise GpusimError(f"microbench case {p.case}: a resolve out of EDRAM; {machine.name} has no EDRAM")
    m = case_machine(case, machine)
    notes = {"row": case.row}
    if p.case in PER_DRAW:
        few, many = cases.DRAWS_SMALL
        g_few, _ = built(p.case, m, few)
        t_few = run_graph(g_few, m, level, asdict(p), {}, timeline=False).total_ms
        g, more = built(p.case, m, many)
        frame = run_graph(g, m, level, asdict(p), {}, notes={**notes, **more})
        frame.notes["us_per_draw"] = (frame.total_ms - t_few) * 1000 / (many - few)
        return frame
    g, more = built(p.case, m)
    return run_graph(g, m, level, asdict(p), {}, listener, notes={**notes, **more})


_BUILT: dict[tuple, tuple] = {}


def built(case: str, machine: Machine, *args) -> tuple:
    """(graph, notes) of ``case`` for ``machine``: evaluated once per case and what its
    evaluation reads of the machine (``evaluation_key``), so that a calibration costing it under
    many constants evaluates its pixels once; traced-only builds (``gpusim.draws.evaluation``)
    are kept apart."""
    key = (case, evaluation_key(machine), args, evaluation.pixels())
    if key not in _BUILT:
        _BUILT[key] = cases.CASES[case].build(machine, *args)
    return _BUILT[key]


def evaluation_key(machine: Machine) -> tuple:
    """What a case's evaluation reads of a machine: its fp16 ALUs and early Z (the draws'
    ``run_draw(machine=...)``) and its Hi-Z tile (the hidden quads' coarse state)."""
    return (machine.gpu, machine.has_fp16_alu, machine.early_z_per_pixel,
            tuple(machine[k] for k in ("hiz_tile_w_px", "hiz_tile_h_px")))


def forget_evaluations() -> None:
    """Drop the cases' evaluated graphs (``gpusim.technique.registry.forget``)."""
    _BUILT.clear()


def micro_us(frame: FrameResult) -> float:
    """The row's metric of a case's frame: the batch in microseconds, or per draw."""
    return frame.notes.get("us_per_draw", frame.total_ms * 1000)


def metric(frame: FrameResult, name: str) -> float:
    """A micro row's metric (``us`` or ``us_per_draw``): ``micro_us``."""
    if name not in ("us", "us_per_draw"):
        raise GpusimError(f"microbench has no metric {name!r} (us, us_per_draw)")
    return micro_us(frame)
