"""One fidelity level's rows, predicted in a process of its own for ``level_times.timed_levels``:
``python -m gpusim.validation.level_run LEVEL`` prints every field of each row as JSON (floats
in full, so the parent reads back the same numbers). A refused run prints its one line on
stderr and exits with status 2."""
from __future__ import annotations

import dataclasses
import json
import sys

from gpusim.draws import evaluation
from gpusim.errors import GpusimError
from gpusim.records.rows import RowResult
from gpusim.validation.reproduce import predict_rows


def level_rows(level: str) -> list[RowResult]:
    """``level``'s rows as a level run alone predicts them: no picture or listing made, each
    technique's evaluations dropped after its group of rows."""
    with evaluation.without_pictures():
        return predict_rows(level, keep_evaluations=False)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m gpusim.validation.level_run LEVEL", file=sys.stderr)
        return 2
    try:
        rows = level_rows(argv[0])
    except GpusimError as exc:
        print(f"gpusim: {exc}", file=sys.stderr)
        return 2
    json.dump([dataclasses.asdict(r) for r in rows], sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
