"""What the commands load before they answer: ``gpusim --help``, ``--version`` and an input
refused before any technique or machine is loaded import no numpy, numba, scipy or pandas (issue 32, item 3:
each of those costs a tenth of a second or more of start-up). Checked in a fresh interpreter, on
``sys.modules`` after the command, not on timings."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "numba", "scipy", "pandas", "matplotlib")
PROBE = """
import sys
from gpusim.cli import main
try:
    status = main(sys.argv[1:])
except SystemExit as exc:  # --help and --version exit from argparse
    status = exc.code
print("LOADED", *sorted(m for m in {heavy} if m in sys.modules), file=sys.stderr)
"""


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["run", "--help"],
                                  ["run", "ssao_blur", "--machine", "no_such_machine"],
                                  ["run", "ssao_blur", "--machine", "x360", "--set", "novalue"]])
def test_no_heavy_import_before_the_answer(argv):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=60)
    loaded = [ln for ln in done.stderr.splitlines() if ln.startswith("LOADED")]
    assert loaded == ["LOADED"], done.stderr


@pytest.mark.parametrize("level", ["roofline", "analytic"])
def test_a_traced_level_loads_no_numba_or_pandas(level):
    """A level that evaluates no pixel calls no kernel, so numba is never imported
    (``gpusim.shader.jit``), and its rows need no DataFrame."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = ["run", "ssao_blur", "--machine", "x360", "--level", level, "--json"]
    done = subprocess.run([sys.executable, "-c", PROBE.format(heavy=("numba", "pandas")), *argv],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    loaded = [ln for ln in done.stderr.splitlines() if ln.startswith("LOADED")]
    assert loaded == ["LOADED"], done.stderr
