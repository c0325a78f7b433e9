"""The records that techniques, the reproduction driver and its checks share.

``Row`` is what a technique declares it covers (a published row id with the parameters and machine
that reproduce it); ``RowResult`` is one row's prediction beside the published figure; ``LevelRun``
is one fidelity level's rows and the time they took. Techniques
import this module, never the driver (``gpusim.validation.reproduce``), so the flow stays one-way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

PREDICTED = "predicted"
NOT_SET_UP = "not set up"


@dataclass(frozen=True)
class Row:
    """A published row a technique covers: its id, the parameters and machine that reproduce it,
    and the metric of the result that is compared (the technique's ``metric`` names). With
    ``against``, the row is a ratio: the metric of this run over the metric of the run with
    those parameters changed (a time ratio such as SSAO against HBAO)."""

    id: str
    params: dict
    machine: str
    metric: str
    against: dict | None = None


@dataclass(frozen=True)
class RowResult:
    """One row: today's prediction (None when no technique sets the row up yet), the published
    figure, the error, and for a released row its blind prediction and blind error."""

    id: str
    technique: str
    machine: str
    level: str
    predicted: float | None
    published: float | tuple[float, float] | None
    withheld: bool
    error_pct: float | None
    bottleneck: str
    blind_prediction: float | None = None
    blind_error_pct: float | None = None
    status: str = PREDICTED

    @property
    def released(self) -> bool:
        return self.blind_prediction is not None

    def to_json(self) -> dict:
        pub = list(self.published) if isinstance(self.published, tuple) else self.published
        return {"id": self.id, "predicted": self.predicted, "published": pub,
                "withheld": self.withheld, "error_pct": self.error_pct,
                "bottleneck": self.bottleneck, "level": self.level,
                "blind_prediction": self.blind_prediction, "blind_error_pct": self.blind_error_pct,
                "status": self.status}


@dataclass(frozen=True)
class LevelRun:
    """One fidelity level's rows and the wall time its cost model took over all of them."""

    level: str
    rows: list[RowResult]
    run_s: float

    @property
    def errors(self) -> list[float]:
        return [abs(r.error_pct) for r in self.rows if r.error_pct is not None]

    @property
    def median_abs_error_pct(self) -> float:
        # by hand, not numpy's median: this module is read by the registry, which ``gpusim --help``
        # and every refused input load without numpy; the same figure: the middle value, or the two
        # middle ones' sum halved as numpy's mean of them is, and NaN if an error is NaN
        errors = sorted(self.errors)
        if not errors or any(math.isnan(e) for e in errors):
            return math.nan
        mid = len(errors) // 2
        return float(errors[mid]) if len(errors) % 2 else float((errors[mid - 1] + errors[mid]) / 2)

    @property
    def max_abs_error_pct(self) -> float:
        return max(self.errors) if self.errors else math.nan

    def to_json(self) -> dict:
        return {"level": self.level, "published_rows": len(self.errors),
                "median_abs_error_pct": self.median_abs_error_pct,
                "max_abs_error_pct": self.max_abs_error_pct, "run_s": self.run_s,
                "rows": [r.to_json() for r in self.rows]}
