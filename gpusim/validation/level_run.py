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
from gpusim.validation.reproduce import predict_rows


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m gpusim.validation.level_run LEVEL", file=sys.stderr)
        return 2
    try:
        with evaluation.without_pictures():
            rows = predict_rows(argv[0], keep_evaluations=False)
    except GpusimError as exc:
        print(f"gpusim: {exc}", file=sys.stderr)
        return 2
    json.dump([dataclasses.asdict(r) for r in rows], sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
