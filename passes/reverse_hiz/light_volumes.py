"""``reverse_hiz``'s light volumes and what the scene makes of them, before any draw: the
volumes (``Volume``, ``VOLUMES``, the talk's cases A, B, C), the scene's inputs the light
shaders read, each light's shader constants, and the float64 brute-force reference
(``reference_lit``) with the case each volume observes in the scene (``observed_cases``). The
draws, the frame and its notes are ``passes.reverse_hiz.volumes``'.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gpusim.draws import evaluation
from gpusim.draws.geometry import Polyhedron, light_volume
from gpusim.draws.geometry_draw import rasterize_triangles
from gpusim.draws.render_state import DepthStencil, compare, d24
from gpusim.errors import GpusimError
from passes.tiled_deferred.lights import gbuffer_inputs

CASES = ("A", "B", "C")
CASE_DOC = {"A": "in front of every surface", "B": "behind a surface", "C": "around a surface"}
OFF_SCREEN = "-"  # the observed case of a volume that covers no pixel


@dataclass(frozen=True)
class Volume:
    """A point light and its volume: ``case`` as it is placed in the ``volumes`` scene (A in front
    of every surface, B behind one, C around one), the sphere's ``center`` (world, m) and
    ``radius_m``, the light's linear RGB ``colour``."""

    name: str
    case: str
    center: tuple[float, float, float]
    radius_m: float
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self):
        if self.case not in CASES:
            raise GpusimError(f"volume {self.name}: case {self.case!r} is not one of {', '.join(CASES)}")
        if not (isinstance(self.radius_m, (int, float)) and math.isfinite(self.radius_m)
                and self.radius_m > 0):
            raise GpusimError(f"volume {self.name}: radius {self.radius_m!r} m draws nothing "
                              f"(a light volume needs a radius > 0)")
        if len(self.center) != 3 or not all(math.isfinite(c) for c in self.center):
            raise GpusimError(f"volume {self.name}: centre {self.center!r} is not a finite point")

    @property
    def polyhedron(self) -> Polyhedron:
        return light_volume(np.asarray(self.center, np.float64), float(self.radius_m), self.name)


VOLUMES: tuple[Volume, ...] = (
    # A: in the empty space between the camera and the surfaces, touching nothing
    Volume("a_crate_air", "A", (2.0, 3.2, 3.0), 0.9, (1.0, 0.8, 0.5)),
    Volume("a_left_air", "A", (-2.0, 2.6, 5.0), 0.7, (0.5, 0.7, 1.0)),
    Volume("a_near", "A", (0.5, 1.5, 6.5), 0.5, (1.0, 1.0, 0.8)),
    # B: behind the left partition, the right partition and the back wall: fully occluded
    Volume("b_left_partition", "B", (-4.0, 2.0, -4.5), 0.8, (1.0, 0.5, 0.3)),
    Volume("b_right_partition", "B", (4.5, 1.3, -5.5), 0.7, (0.3, 1.0, 0.5)),
    Volume("b_back_wall", "B", (3.0, 3.0, -13.0), 1.2, (0.8, 0.8, 1.0)),
    # C: cutting the floor, the left partition, the pillar, the back wall, a crate
    Volume("c_floor", "C", (0.0, 0.2, 1.5), 1.6, (1.0, 0.9, 0.7)),
    Volume("c_partition", "C", (-3.0, 2.5, -1.2), 1.2, (0.6, 0.8, 1.0)),
    Volume("c_pillar", "C", (0.3, 2.0, -6.0), 1.5, (1.0, 0.6, 0.4)),
    Volume("c_back_floor", "C", (2.0, 0.5, -8.5), 1.8, (0.7, 1.0, 0.7)),
    Volume("c_crate", "C", (-2.4, 0.6, 3.2), 1.0, (1.0, 0.7, 0.9)),
)


@lru_cache(maxsize=2)
def scene_inputs(scene: str, width: int, height: int):
    """(the scene's G-buffer, the light shaders' textures and camera constants, its depth
    buffer as a ``DepthStencil``). The texels are the G-buffer's at every level (the depth
    buffer the volumes are tested against is geometry's, ``gpusim.draws.evaluation``)."""
    from gpusim.scene.raster import render  # deferred: it imports numba, heavy

    gb = render(scene, width, height)
    with evaluation.evaluating(True):
        inputs = gbuffer_inputs(gb)
    depth = inputs.texels["depth"][..., 0]
    return gb, inputs, DepthStencil(depth, np.zeros(depth.shape, np.uint8))


def light_constants(camera, v: Volume) -> tuple[tuple, tuple]:
    """(view-space position and 1/r^2, colour): the light shader's constants."""
    eye = np.asarray(camera.position, np.float64)
    pos = camera.basis() @ (np.asarray(v.center, np.float64) - eye)
    return (float(pos[0]), float(pos[1]), float(pos[2]), 1.0 / v.radius_m ** 2), tuple(map(float, v.colour))


def observed_cases(scene: str, width: int, height: int, volumes: tuple[Volume, ...],
                   reference: "Reference") -> dict[str, str]:
    """Each volume's case as the scene makes it: C when a surface point lies inside its sphere,
    else A when some pixel of its front faces passes the depth test (LESS_EQUAL, no Hi-Z), else
    B when its front faces cover a pixel, else ``OFF_SCREEN``."""
    gb, _, held = scene_inputs(scene, width, height)
    out = {}
    for k, vol in enumerate(volumes):
        if reference.inside[k].any():
            out[vol.name] = "C"
            continue
        frags = rasterize_triangles(vol.polyhedron.triangles, gb.camera, "back")
        seen = frags.covered & compare("LESS_EQUAL", d24(frags.depth), held.depth)
        out[vol.name] = OFF_SCREEN if not frags.covered.any() else "A" if seen.any() else "B"
    return out


@dataclass(frozen=True, eq=False)
class Reference:
    """The float64 brute force: ``lit`` (H, W, 3) the sum over lights of each contribution where
    the surface point lies inside the light's sphere (``inside``, (V, H, W) bool), from the same
    stored G-buffer texels the shaders fetch."""

    lit: np.ndarray
    inside: np.ndarray


@lru_cache(maxsize=2)
def reference_lit(scene: str, width: int, height: int, volumes: tuple[Volume, ...] = VOLUMES) -> Reference:
    """The brute-force lighting of ``volumes`` over the scene's stored G-buffer (float64)."""
    gb, inputs, _ = scene_inputs(scene, width, height)
    t = inputs.texels
    z = t["depth"][..., 0].astype(np.float64)
    dist = inputs.kz / (z - inputs.kw)
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    ndc_x, ndc_y = np.meshgrid(u * 2.0 - 1.0, 1.0 - v * 2.0)
    P = np.stack([ndc_x * inputs.tan_half[0] * dist, ndc_y * inputs.tan_half[1] * dist, dist], -1)
    N = t["normal"][..., :3].astype(np.float64) * 2.0 - 1.0
    albedo = t["albedo"][..., :3].astype(np.float64)
    lit = np.zeros((height, width, 3))
    inside = np.zeros((len(volumes), height, width), bool)
    for k, vol in enumerate(volumes):
        c, colour = light_constants(gb.camera, vol)
        L = np.asarray(c[:3]) - P
        d2 = np.einsum("...i,...i", L, L)
        x = d2 / vol.radius_m ** 2
        inside[k] = x < 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            ndl = np.clip(np.einsum("...i,...i", N, L) / np.sqrt(d2), 0.0, 1.0)
        win = np.clip(1.0 - x * x, 0.0, 1.0)
        add = albedo * np.asarray(colour) * (ndl * win * win / (d2 + 1.0))[..., None]
        lit += np.where(inside[k][..., None], add, 0.0)
    return Reference(lit, inside)
