"""Reproduce the talk's tables: predict every published row the implemented techniques cover.

``predict_rows`` runs each row's technique with the row's parameters on its machine and level;
``RowResult`` records pair the prediction with the published figure and its error.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from gpusim.cost.costing import evaluation_for
from gpusim.cost.listen import run_keywords
from gpusim.records.frame import FrameResult
from gpusim.cost.levels import MAIN_LEVEL, check_level
from gpusim.machines import Machine, load_machine
from gpusim.technique import protocol
from gpusim.technique.params import make_params
from gpusim.validation.published import Published, load_published
from gpusim.records.row_id import RowId
from gpusim.records.rows import NOT_SET_UP, Row, RowResult  # noqa: F401  (Row: re-exported)
from gpusim.technique.registry import all_techniques, forget, forget_everything

if TYPE_CHECKING:  # pandas is imported where a DataFrame is built: a run needs none
    import pandas as pd


def all_rows() -> dict:
    """Row id -> (technique module, row spec) for every row a registered technique covers, in
    the order of the published figures (the talk's tables), then any rows they do not list."""
    rows = {row.id: (tech, row) for tech in all_techniques().values()
            for row in protocol.rows(tech)}
    order = {rid: k for k, rid in enumerate(load_published())}
    return dict(sorted(rows.items(), key=lambda kv: order.get(kv[0], len(order))))


def row_bottleneck(frame: FrameResult, metric: str, tech=None) -> str:
    """The bottleneck of the largest step the row's metric covers (a technique may say which
    steps those are with ``metric_steps``)."""
    steps = protocol.metric_steps(tech, frame, metric)
    if not steps:
        return "none"
    return max(steps, key=lambda s: s.total_clk).bottleneck


def run_row(tech, row, machine: Machine, level: str, *, listener=None,
            between=None) -> tuple[float, FrameResult]:
    """A row's predicted value and the frame behind it, its draws evaluated as ``level`` needs
    them (``costing.evaluation_for``: traced only at a level that reads no pixel); ``listener``
    (``gpusim.cost.listen``) is told every draw and resolve the row's runs cost; ``between`` (if
    given) is called after the row's own run and before the run it is measured against."""
    kw = run_keywords(tech.run, listener)
    with evaluation_for(level):
        frame = tech.run(make_params(tech.Params, row.params), machine, level, **kw)
    value = protocol.metric(tech, frame, row.metric)
    if row.against:
        if between is not None:
            between()
        with evaluation_for(level):
            other = tech.run(make_params(tech.Params, {**row.params, **row.against}), machine, level, **kw)
        value = value / protocol.metric(tech, other, row.metric)
    return value, frame


def row_groups(items: list[tuple]) -> list[list[tuple]]:
    """``(technique, row, ...)`` items in groups of one technique and one set of parameters,
    each group's ratio rows last, the groups in technique-name order (then as they first come).
    The rows of a group share their evaluations (machines and metrics differ), so that a caller
    that drops a technique's evaluations after each group (``technique.forget``) holds one
    group's at a time: its peak memory is the largest group's, not the sum of all."""
    groups: dict[tuple, list] = {}
    for item in items:
        groups.setdefault((item[0].NAME, repr(sorted(item[1].params.items()))), []).append(item)
    return [sorted(g, key=lambda item: bool(item[1].against))
            for g in sorted(groups.values(), key=lambda g: g[0][0].NAME)]


def predict_rows(level: str = MAIN_LEVEL, machines: dict[str, Machine] | None = None,
                 ids: list[str] | None = None, *, listener=None,
                 keep_evaluations: bool = True) -> list[RowResult]:
    """Every covered row (or those of ``ids``) predicted at ``level``, in the published order;
    ``listener`` is told every draw and resolve costed on the way. The rows are run in groups
    (``row_groups``), so that with ``keep_evaluations=False`` what the technique keeps
    (``technique.forget``) is dropped after each group, and after its last group all it keeps
    (``forget_everything``: its scenes and G-buffers too)."""
    check_level(level)
    machines = dict(machines or {})
    published = load_published()
    wanted = [(tech, row, rid) for rid, (tech, row) in all_rows().items() if ids is None or rid in ids]
    order = {rid: k for k, (_, _, rid) in enumerate(wanted)}
    out = []
    groups = row_groups(wanted)
    for g, items in enumerate(groups):
        for k, (tech, row, rid) in enumerate(items):
            last = k == len(items) - 1 and not keep_evaluations
            between = (lambda t=tech: forget(t)) if last else None
            out.append(_predict(rid, tech, row, machines, level, listener, published, between))
        if not keep_evaluations:
            tech = items[0][0]
            done = g == len(groups) - 1 or groups[g + 1][0][0] is not tech
            (forget_everything if done else forget)(tech)
    return sorted(out, key=lambda r: order[r.id])


def _predict(rid: str, tech, row, machines: dict, level: str, listener, published,
             between=None) -> RowResult:
    """One row's prediction beside its published figure (``between``: see ``run_row``)."""
    if row.machine not in machines:
        machines[row.machine] = load_machine(row.machine)
    pred, frame = run_row(tech, row, machines[row.machine], level, listener=listener, between=between)
    pub: Published | None = published.get(rid)
    return RowResult(
        rid, tech.NAME, row.machine, level, pred,
        None if pub is None else pub.value,
        bool(pub and pub.withheld),
        None if pub is None else pub.error_pct(pred),
        row_bottleneck(frame, row.metric, tech),
        None if pub is None else pub.blind_prediction,
        None if pub is None else pub.blind_error_pct)


def not_set_up_rows(level: str = MAIN_LEVEL) -> list[RowResult]:
    """The published rows no implemented technique sets up yet (reported as such, not as errors):
    together with ``predict_rows`` they cover exactly the contract's ids."""
    covered = all_rows()
    return [RowResult(rid, "", RowId.parse(rid).machine, level, None, pub.value, pub.withheld, None, "none",
                      pub.blind_prediction, pub.blind_error_pct, NOT_SET_UP)
            for rid, pub in load_published().items() if rid not in covered]


def rows_frame(rows: list[RowResult]) -> pd.DataFrame:
    import pandas as pd  # deferred: pandas is slow to import

    return pd.DataFrame([{**r.to_json(), "technique": r.technique, "machine": r.machine,
                          "published": r.to_json()["published"]} for r in rows])


class _ShadedDraws:
    """A listener keeping every shaded draw it is told, once per machine and run."""

    def __init__(self):
        self.seen: dict[tuple[str, int], tuple[Machine, object]] = {}  # holds the runs: ids stay unique

    def on_draw(self, machine, run, cost) -> None:
        if run.draw.coverage.pixels:
            self.seen.setdefault((machine.name, id(run)), (machine, run))


def row_draws(level: str = MAIN_LEVEL) -> tuple[list[RowResult], list[tuple[Machine, object]]]:
    """The rows at ``level`` and every shaded draw (machine, ``DrawRun``) their passes cost,
    each once, wherever it was costed from (a tile draw, a technique's own draw list): the
    draws a level's speed or agreement is measured on."""
    draws = _ShadedDraws()
    rows = predict_rows(level, listener=draws)
    return rows, list(draws.seen.values())
