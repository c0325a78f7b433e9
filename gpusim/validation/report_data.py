"""The reproduction report's records (``ReportData``): what every part of the report reads,
computed here, where the report is driven, so that no table or technique section runs the model.

The rows are costed at each level once (``report_data``); a technique's frames are taken for its
section and dropped after it (``ReportData.frames_of``), and with them whatever else its section
shows (its ``REPORT_DATA``, a callable ``collect(data)``: the runs no row makes, costed into the
frames by ``take_runs``, and the figures it computes besides, a dict read back by ``study``).
A section is then a function of these records alone.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field, replace

from gpusim.cost.levels import LEVELS, MAIN_LEVEL
from gpusim.machines import load_machine
from gpusim.records.frame import FrameResult
from gpusim.records.rows import LevelRun, RowResult
from gpusim.technique.params import make_params
from gpusim.technique.registry import forget, report_collector
from gpusim.validation.level_times import timed_levels
from gpusim.validation.reproduce import all_rows, not_set_up_rows, predict_rows, row_groups

MACHINES = ("x360", "ps3")


RunKey = tuple[str, str, object]
"""A technique run: (technique name, machine name, the technique's ``Params`` instance)."""


@dataclass(frozen=True)
class ReportData:
    """The records the report reads, computed once per report.

    - ``levels``: each costed fidelity level's rows and run time (``timed_levels``), the main
      level always among them;
    - ``not_set_up``: the published rows no technique sets up yet (``not_set_up_rows``);
    - ``frames``: the main-level frame of every distinct run behind a covered row of the
      techniques taken (``take_frames``), keyed by ``RunKey``: the row's own parameters and, for
      a ratio row, the run it is divided by (rows that share parameters share one frame). The
      report takes a technique's frames for its section and drops them after it
      (``forget_frames``): frames are mostly images, and holding every technique's to the end
      would hold them all at once;
    - ``row_runs``: row id -> the key of its own run, so ``row_frame(rid)`` is the frame whose
      metric is the row's main-level prediction;
    - ``studies``: technique name -> the figures its section shows that are no frame (what its
      ``REPORT_DATA`` returned), held, like its frames, for its section only.

    Sections look frames up by row id or by (technique, machine, parameters); a lookup of a run
    that is not here raises ``KeyError`` rather than running it quietly. The methods that run
    the model (``take_frames``, ``take_runs``, ``what_if``) are called where the records are
    built (here and in a technique's ``REPORT_DATA``), never by a section.
    """

    levels: dict[str, LevelRun]
    not_set_up: list[RowResult]
    frames: dict[RunKey, FrameResult]
    row_runs: dict[str, RunKey]
    studies: dict[str, dict] = field(default_factory=dict)

    @property
    def rows(self) -> list[RowResult]:
        """The main level's rows, in registry order."""
        return self.levels[MAIN_LEVEL].rows

    def row(self, rid: str, level: str = MAIN_LEVEL) -> RowResult | None:
        """Row ``rid`` at ``level``; None when that level was not costed in this report."""
        run = self.levels.get(level)
        if run is None:
            return None
        for r in run.rows:
            if r.id == rid:
                return r
        raise KeyError(f"{rid}: not a covered row")

    def row_frame(self, rid: str) -> FrameResult:
        """The main-level frame of row ``rid``'s own run."""
        return self.frames[self.row_runs[rid]]

    def find(self, tech, machine: str, params=None) -> FrameResult | None:
        """The main-level frame of ``tech`` run with ``params`` (its ``Params`` or a dict of
        overrides) on ``machine``, if a covered row (or the run a ratio row divides by) made
        that run; else None."""
        return self.frames.get(run_key(tech, machine, params))

    def frame(self, tech, machine: str, params=None) -> FrameResult:
        """As ``find``, for a run that must be here (a row's, or one its ``REPORT_DATA`` took)."""
        key = run_key(tech, machine, params)
        if key not in self.frames:
            raise KeyError(f"{tech.NAME} on {machine} with {params or {}} is not the run of a "
                           f"covered row nor one its REPORT_DATA took (take_runs)")
        return self.frames[key]

    def study(self, tech) -> dict:
        """The figures ``tech``'s ``REPORT_DATA`` computed for its section (``take_frames``)."""
        return self.studies[tech.NAME]

    def take_frames(self, tech) -> None:
        """Cost the main-level frames of ``tech``'s rows (``main_frames``) into ``frames``, a
        group of rows at a time (``row_groups``), each group's evaluations dropped after it;
        then what else its section shows (its ``REPORT_DATA``, into ``frames`` and
        ``studies``)."""
        rows = all_rows()
        for group in row_groups([rows[r.id] for r in self.rows if r.technique == tech.NAME]):
            main_frames([row.id for _, row in group], self.frames, self.row_runs)
            forget(tech)
        collect = report_collector(tech)
        if collect is not None:
            self.studies[tech.NAME] = collect(self) or {}

    def take_runs(self, tech, params=None, machines=MACHINES, images=None,
                  drop_evaluations: bool = True) -> None:
        """Cost ``tech`` with ``params`` (its ``Params`` or a dict of overrides) at the main
        level on each of ``machines`` into ``frames``, skipping a run already there (a row's):
        a run a section shows that no row makes. ``images`` (machine name -> the names, or name
        prefixes, of the images to keep, or None for all; a machine not named keeps none;
        ``images`` None: every machine keeps all) trims each new frame to what its section
        writes, so that a technique's frames held for its section stay small.
        The technique's evaluations are dropped after the machines have read them unless
        ``drop_evaluations`` is False (runs that share them across parameter sets)."""
        for name in machines:
            key = run_key(tech, name, params)
            if key in self.frames:
                continue
            frame = tech.run(key[2], load_machine(name), MAIN_LEVEL)
            keep = None if images is None else images.get(name, ())
            if keep is not None:
                frame = replace(frame, images={k: v for k, v in frame.images.items()
                                               if k.startswith(tuple(keep))})
            self.frames[key] = frame
        if drop_evaluations:
            forget(tech)

    def forget_frames(self, tech) -> None:
        """Drop the frames of ``tech``'s runs and its study (its section has read them; no other
        part of the report reads a technique's frames)."""
        for key in [k for k in self.frames if k[0] == tech.NAME]:
            del self.frames[key]
        self.studies.pop(tech.NAME, None)

    @contextmanager
    def frames_of(self, tech):
        """Inside: ``tech``'s frames are here (``take_frames``); dropped on leaving."""
        self.take_frames(tech)
        try:
            yield
        finally:
            self.forget_frames(tech)

    def what_if(self, ids: list[str], machine) -> dict[str, float]:
        """Row id -> main-level prediction of the rows ``ids`` of ``machine``'s name, costed on
        ``machine`` (a changed constant). This runs the model: a what-if is a run no record
        holds, asked for by a technique's ``REPORT_DATA``. The evaluations of one row are kept (a search asks for it again and again); those of many
        are dropped a group at a time."""
        return {r.id: r.predicted for r in
                predict_rows(MAIN_LEVEL, machines={machine.name: machine}, ids=list(ids),
                             keep_evaluations=len(ids) == 1)}


def run_key(tech, machine: str, params=None) -> RunKey:
    """The key of a run. ``params`` is the technique's ``Params`` or a dict of overrides (made
    into one), so that ``{}`` and the defaults spelled out are the same run."""
    if not isinstance(params, tech.Params):
        params = make_params(tech.Params, params or {})
    return tech.NAME, machine, params


def main_frames(ids: list[str] | None = None, frames: dict | None = None,
                row_runs: dict | None = None) -> tuple[dict[RunKey, FrameResult], dict[str, RunKey]]:
    """The main-level frame of every distinct run behind the covered rows (or those of ``ids``):
    each row's run and, for a ratio row, the run it divides by (the calls ``run_row`` makes),
    each run once (added to ``frames`` and ``row_runs`` when given, skipping the runs already
    there)."""
    machines: dict = {}
    frames = {} if frames is None else frames
    row_runs = {} if row_runs is None else row_runs
    for rid, (tech, row) in all_rows().items():
        if ids is not None and rid not in ids:
            continue
        if row.machine not in machines:
            machines[row.machine] = load_machine(row.machine)
        runs = [row.params] + ([{**row.params, **row.against}] if row.against else [])
        for params in runs:
            key = run_key(tech, row.machine, params)
            if key not in frames:
                frames[key] = tech.run(key[2], machines[row.machine], MAIN_LEVEL)
        row_runs[rid] = run_key(tech, row.machine, row.params)
    return frames, row_runs


def report_data(levels: list[str]) -> ReportData:
    """Cost and time ``levels`` (the main one added if missing) and collect the rows not set
    up: the records the report reads, computed once; the frames are taken a technique at a
    time (``ReportData.frames_of``)."""
    if MAIN_LEVEL not in levels:
        levels = [lv for lv in LEVELS if lv in levels or lv == MAIN_LEVEL]
    return records_of(timed_levels(levels))


def records_of(by_level: dict[str, LevelRun]) -> ReportData:
    """The report's records of rows already costed (``by_level``, the main level among them),
    with the rows not set up and no frame taken yet."""
    return ReportData(by_level, not_set_up_rows(MAIN_LEVEL), {}, {})
