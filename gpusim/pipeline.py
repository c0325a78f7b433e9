"""Evaluated passes and their costs: the shared step between a technique's images and its frame.

A technique evaluates its draws once (images and traces are machine-independent) as
``EvaluatedPass`` records, then ``cost_passes`` costs them on a machine at a level: each draw,
followed on Xenos by the resolve of each of its targets into a texture when the pass needs them
(RSX renders straight into memory and needs none).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gpusim.draw import DrawRun, cost_draw, cost_resolve, program
from gpusim.frame import PassCost
from gpusim.machines import Machine
from gpusim.units.coverage import Coverage


@dataclass(frozen=True)
class EvaluatedPass:
    name: str
    run: DrawRun
    resolve: bool = True


def restrict(ep: EvaluatedPass, mask: np.ndarray) -> EvaluatedPass:
    """The same evaluated draw shading only ``mask`` (the tiles Hi-stencil or classification let
    through): its trace, outputs and fetch coordinates are reused, only what is costed shrinks."""
    d = ep.run.draw
    cov = Coverage(d.coverage.width, d.coverage.height, mask)
    return replace(ep, run=replace(ep.run, draw=replace(d, coverage=cov), lines={}))


def cost_pass(machine: Machine, ep: EvaluatedPass, level: str) -> PassCost:
    """A draw, then on Xenos one resolve per render target when the pass needs its results as
    textures (each MRT is a surface of its own in EDRAM and resolves on its own)."""
    steps = [cost_draw(machine, ep.run, level)]
    if ep.resolve and machine.gpu == "xenos":
        for i, rt in enumerate(ep.run.draw.targets):
            name = f"{ep.name}_resolve" + (f"_{rt.name}" if i else "")
            steps.append(cost_resolve(machine, name, rt.width, rt.height, rt.format, rt.format, level))
    return PassCost(ep.name, tuple(steps))


def cost_passes(machine: Machine, evaluated, level: str) -> tuple[list[PassCost], dict[str, str]]:
    passes = [cost_pass(machine, ep, level) for ep in evaluated]
    listings = {ep.name: program(ep.run, machine).listing() for ep in evaluated}
    return passes, listings
