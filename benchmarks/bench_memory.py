"""Peak memory of ``gpusim run`` against each technique's estimate: ``python benchmarks/bench_memory.py``.

Each built-in technique is run at its default parameters at several frame sizes (and, for
``tiled_deferred``, several light counts) in a fresh process; its peak resident memory is
measured by the kernel (``ru_maxrss`` of the child) and printed beside the technique's
``peak_bytes`` estimate (``gpusim.budget``), with the least-squares line ``base + per_px x pixels``
through the measurements: the figures the estimates' constants were read from, rerunnable.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from gpusim import technique
from gpusim.params import make_params

SIZES = ((320, 180), (640, 360), (1280, 720), (1920, 1080))
CASES = {
    "ssao_blur": [{}],
    "ssao": [{}, {"method": "hbao"}, {"bilateral_upsample": "true"}],
    "tiled_deferred": [{}, {"extra_lights": "1000"}, {"lights": "every_tile"}],
}


def peak_mb(args: list[str]) -> float:
    """Peak resident MB of one ``gpusim run`` in a fresh process."""
    exe = Path(sys.executable).with_name("gpusim")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "gpusim.cli"]
    code = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
            "stdout=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code, *cmd, "run", *args], check=True,
                         capture_output=True, text=True).stdout
    return int(out.split()[-1]) / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("techniques", nargs="*", default=list(CASES))
    args = ap.parse_args()
    print(f"{'technique':15s} {'parameters':28s} {'size':>10s} {'measured MB':>11s} {'estimate MB':>11s}")
    for name in args.techniques:
        tech = technique.get(name)
        for case in CASES[name]:
            px, mb = [], []
            for w, h in SIZES:
                sets = {**case, "width": str(w), "height": str(h)}
                measured = peak_mb([name, "--machine", "x360"] + [f"--set={k}={v}" for k, v in sets.items()])
                est = tech.peak_bytes(make_params(tech.Params, sets)).peak_bytes / 2**20
                px.append(w * h)
                mb.append(measured)
                label = ",".join(f"{k}={v}" for k, v in case.items()) or "defaults"
                print(f"{name:15s} {label:28s} {w:>4d}x{h:<5d} {measured:11.0f} {est:11.0f}", flush=True)
            per_px, base = np.polyfit(px, mb, 1)
            print(f"{'':15s} fit: base {base:.0f} MB + {per_px * 2**20:.0f} bytes/px")


if __name__ == "__main__":
    main()
