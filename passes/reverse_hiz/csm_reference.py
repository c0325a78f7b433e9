"""The float64 reference of the CSM shadow mask, a ray-cast shadow map and the min/max map.

What the ``reverse_hiz`` CSM variants must reproduce (within the L8 mask's storage precision):

- World position of each pixel from its D24 depth: the view depth of the stored code (the exact
  form of ``GBuffer.view_depth``) along the pixel-centre ray (``raytrace.pixel_rays``). Sky pixels
  (``D24_MAX``) are lit (mask 1) and in no cascade.
- Cascade: ``csm_cascades.cascade_of`` (lowest index whose receiver cuboid holds the point, -1 for
  none; a pixel in none is lit).
- Shadow test: ``(u, v, z) = OrthoCamera.to_texel(p)`` of the pixel's cascade and the reference
  depth ``ref = z - bias`` with ``bias = cascade.depth_bias(bias_texels)`` (``bias_texels`` texel
  widths along the light, default 3: enough against acne on flat ground for suns above ~35
  degrees with the 3x3 tent, whose taps reach 2.1 texels away; faces at grazing angles to the
  sun keep some). Stored codes read as ``code / D24_MAX``; a texel is lit when
  ``ref <= stored`` (LESS_EQUAL).
- PCF (``pcf``), the kernel the GPUs implement: texel (i, j) has its centre at ((i + 0.5) / S,
  (j + 0.5) / S), addressing clamps to the edge; ``x = u S - 0.5``, ``y = v S - 0.5``,
  ``i0 = floor(x)``, ``j0 = floor(y)``, ``fx = x - i0``, ``fy = y - j0``; the four lit values are
  mixed with weights (1-fx)(1-fy), fx(1-fy), (1-fx)fy, fx fy, evaluated as two lerps along x and
  one along y (the same weights, and an all-lit footprint gives exactly 1, all-shadowed exactly
  0). ``taps = N`` averages N x N such bilinear taps at ``(x + a, y + b)`` for
  ``a, b in {k - (N - 1) / 2 : k = 0..N-1}`` texels (N = 1 the plain 2x2 kernel, N = 2 four
  taps covering 3x3 texels: the tent).
- Output: the mask (float64 in [0, 1]), the cascade per pixel and the L8 code
  ``rint(mask * 255)`` (round half to even, as ``Format.quantize``).

``ray_cast_shadow_map``: a cascade's map computed without the rasterizer, one float64 ray per
texel centre from the box's near face along the light against the scene's triangles
(``tessellate.triangulate``, the triangles the rasterizer draws; ``bvh.build_bvh`` holds them),
the nearest hit's depth in [0, 1] of the box (1: nothing, the clear); surfaces nearer the sun than
the near face are not seen, as the rasterizer clips them.

``min_max_map`` and ``classify``: the talk's "Downsample and dilate SM, keeping track of min and
max depths": blocks of ``block_texels`` square keep their min and max code, then each takes the
min and max of its 3x3 neighbourhood of blocks (clamped at the edges), so the whole PCF footprint
of a receiver in a block is covered when ``block_texels >= ceil(N / 2)``. A receiver is fully lit
when ``ref <= min`` (every footprint texel lit: PCF exactly 1), fully shadowed when ``ref > max``
(exactly 0), partial otherwise: the single-tap pass writes the first two, the PCF pass the rest.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from gpusim.shader.jit import njit, prange

from gpusim.errors import GpusimError
from gpusim.scene.format import Camera, Scene
from gpusim.scene.gbuffer import D24_MAX
from gpusim.scene.tessellate import triangulate
from gpusim.scene.bvh import Bvh, build_bvh
from gpusim.scene.raytrace import STACK_DEPTH, pixel_rays, ray_hit
from passes.reverse_hiz.cascades import Cascade, cascade_of

DEFAULT_BIAS_TEXELS = 3.0
DEFAULT_BLOCK_TEXELS = 8
MAX_TAPS = 8
FULLY_SHADOWED, FULLY_LIT, PARTIAL = 0, 1, 2


@dataclass(frozen=True, eq=False)
class ShadowMask:
    """The reference shadow mask of a view: ``mask`` (H, W) float64 in [0, 1] (1 lit), ``l8``
    (H, W) uint8 its code, ``cascade`` (H, W) int32 (-1: sky or in no cuboid), ``position_m``
    (H, W, 3) float64 world positions (sky: 0), ``sky`` (H, W) bool, and per pixel the shadow
    test's ``u``, ``v``, ``ref`` in its cascade (0 where it has none)."""

    mask: np.ndarray
    l8: np.ndarray
    cascade: np.ndarray
    position_m: np.ndarray
    sky: np.ndarray
    u: np.ndarray
    v: np.ndarray
    ref: np.ndarray

    def cascade_pixels(self, count: int) -> list[int]:
        """Pixels per cascade index 0..count-1."""
        c = self.cascade[self.cascade >= 0]
        return [int(x) for x in np.bincount(c, minlength=count)[:count]]


@dataclass(frozen=True, eq=False)
class MinMaxMap:
    """A shadow map's dilated min/max map: ``min_d24`` and ``max_d24`` (S/B, S/B) uint32 codes,
    ``block_texels`` = B, ``map_texels`` = S."""

    min_d24: np.ndarray
    max_d24: np.ndarray
    block_texels: int
    map_texels: int


def _check_map(name: str, m: np.ndarray) -> np.ndarray:
    m = np.asarray(m)
    if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] < 1:
        raise GpusimError(f"{name}: a shadow map must be square (S, S) D24 codes, got shape {m.shape}")
    if not np.issubdtype(m.dtype, np.integer) or (m.size and (m.min() < 0 or m.max() > D24_MAX)):
        raise GpusimError(f"{name}: shadow map codes must be integers in [0, D24_MAX]")
    return m


def _check_taps(taps: int) -> None:
    if not (isinstance(taps, int) and not isinstance(taps, bool) and 1 <= taps <= MAX_TAPS):
        raise GpusimError(f"PCF taps = {taps!r} must be an integer in [1, {MAX_TAPS}] per side")


def world_positions(depth_d24: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """((H, W, 3) float64 world positions, (H, W) sky) of a D24 depth buffer seen by
    ``camera`` (sky positions are 0)."""
    d = np.asarray(depth_d24)
    if d.shape != (camera.height, camera.width):
        raise GpusimError(f"CSM reference: depth buffer {d.shape} does not match the camera's "
                          f"{camera.height}x{camera.width}")
    sky = d >= D24_MAX
    one_minus_z = (D24_MAX - np.minimum(d, D24_MAX).astype(np.int64)) / D24_MAX
    vd = camera.far * camera.near / (one_minus_z * (camera.far - camera.near) + camera.near)
    pos = np.asarray(camera.position, np.float64) + vd[..., None] * pixel_rays(camera)
    return np.where(sky[..., None], 0.0, pos), sky


def _lerp(a, b, t):
    return a + t * (b - a)


def pcf(shadow_map_d24: np.ndarray, u: np.ndarray, v: np.ndarray, ref: np.ndarray,
        taps: int = 1) -> np.ndarray:
    """The PCF lit fraction (float64, the shape of ``u``) of receivers at texture coordinates
    (``u``, ``v``) with reference depth ``ref`` against a (S, S) D24 map (module docstring)."""
    _check_taps(taps)
    m = _check_map("PCF", shadow_map_d24)
    s = m.shape[0]
    stored = m.astype(np.float64) / D24_MAX
    u, v, ref = (np.asarray(a, np.float64) for a in (u, v, ref))
    total = np.zeros(np.broadcast(u, v, ref).shape)
    offsets = [k - 0.5 * (taps - 1) for k in range(taps)]
    for oy in offsets:
        y = v * s - 0.5 + oy
        j0 = np.floor(y)
        fy = y - j0
        j0 = j0.astype(np.int64)
        ja, jb = np.clip(j0, 0, s - 1), np.clip(j0 + 1, 0, s - 1)
        for ox in offsets:
            x = u * s - 0.5 + ox
            i0 = np.floor(x)
            fx = x - i0
            i0 = i0.astype(np.int64)
            ia, ib = np.clip(i0, 0, s - 1), np.clip(i0 + 1, 0, s - 1)
            lit = [(ref <= stored[j, i]).astype(np.float64) for j, i in
                   ((ja, ia), (ja, ib), (jb, ia), (jb, ib))]
            total += _lerp(_lerp(lit[0], lit[1], fx), _lerp(lit[2], lit[3], fx), fy)
    return total / (taps * taps)


def reference_mask(depth_d24: np.ndarray, camera: Camera, cascades: Sequence[Cascade],
                   shadow_maps: Sequence[np.ndarray | None], *,
                   bias_texels: float = DEFAULT_BIAS_TEXELS, taps: int = 1) -> ShadowMask:
    """The float64 shadow mask of a view: ``shadow_maps[k]`` is cascade k's (S, S) D24 map
    (``None`` is allowed only for a cascade no pixel selects)."""
    _check_taps(taps)
    if len(shadow_maps) != len(cascades):
        raise GpusimError(f"CSM reference: {len(shadow_maps)} shadow maps for {len(cascades)} cascades")
    if not (isinstance(bias_texels, (int, float)) and math.isfinite(bias_texels)):
        raise GpusimError(f"CSM reference: bias_texels = {bias_texels!r} must be a finite number")
    pos, sky = world_positions(depth_d24, camera)
    index = np.where(sky, -1, cascade_of(tuple(cascades), pos)).astype(np.int32)
    mask = np.ones(sky.shape)
    uu, vv, rr = np.zeros(sky.shape), np.zeros(sky.shape), np.zeros(sky.shape)
    for c, sm in zip(cascades, shadow_maps):
        sel = index == c.index
        if not sel.any():
            continue
        if sm is None:
            raise GpusimError(f"CSM reference: cascade {c.index} receives {int(sel.sum())} pixels "
                              f"but has no shadow map")
        if np.asarray(sm).shape != (c.camera.height, c.camera.width):
            raise GpusimError(f"CSM reference: cascade {c.index}'s map is {np.asarray(sm).shape}, its "
                              f"camera {c.camera.height}x{c.camera.width}")
        t = c.camera.to_texel(pos[sel])
        ref = t[:, 2] - c.depth_bias(bias_texels)
        mask[sel] = pcf(sm, t[:, 0], t[:, 1], ref, taps)
        uu[sel], vv[sel], rr[sel] = t[:, 0], t[:, 1], ref
    l8 = np.rint(mask * 255.0).astype(np.uint8)
    return ShadowMask(mask, l8, index, pos, sky, uu, vv, rr)


@njit(cache=True, parallel=True)
def _cast_kernel(origins, d, tmax, lo, hi, child, first, count, split, v0, e1, e2, index, out):
    """The nearest hit along ``d`` within ``tmax`` of each origin (one texel each)."""
    for p in prange(origins.shape[0]):
        stack = np.empty(STACK_DEPTH, np.int64)
        out[p] = ray_hit(origins[p, 0], origins[p, 1], origins[p, 2], d[0], d[1], d[2], tmax,
                         -1, False, lo, hi, child, first, count, split, v0, e1, e2, index, stack)


def scene_bvh(scene: Scene, camera=None) -> Bvh:
    """The BVH of the triangles the rasterizer draws for ``scene`` seen by ``camera`` (default
    the scene's; it sizes infinite planes): build once, cast every cascade against it."""
    return build_bvh(triangulate(scene, camera or scene.camera))


def ray_cast_shadow_map(scene: Scene, cascade: Cascade, camera=None, *,
                        bvh: Bvh | None = None) -> np.ndarray:
    """(S, S) float64: the depth in [0, 1] of cascade's box of the first surface along the light
    through each texel centre (1 where none). ``camera`` is what ``triangulate`` sizes infinite
    planes by (default the scene's camera): pass the one the rasterized map was triangulated
    with (a shadow-map draw that sizes the ground to the light's box passes ``cascade.camera``),
    so both see the same triangles; ``bvh`` (``scene_bvh``) may be passed to reuse one."""
    oc = cascade.camera
    b = oc.basis()
    xs = oc.left + (np.arange(oc.width) + 0.5) / oc.width * (oc.right - oc.left)
    ys = oc.top - (np.arange(oc.height) + 0.5) / oc.height * (oc.top - oc.bottom)
    origin = np.asarray(oc.position, np.float64) + oc.near * b[2]
    grid = origin + xs[None, :, None] * b[0] + ys[:, None, None] * b[1]
    depth_m = oc.far - oc.near
    bvh = bvh or scene_bvh(scene, camera)
    t = np.full(oc.width * oc.height, np.inf)
    if bvh.triangles:
        _cast_kernel(np.ascontiguousarray(grid.reshape(-1, 3)), np.ascontiguousarray(b[2]),
                     float(depth_m), bvh.lo, bvh.hi, bvh.child, bvh.first, bvh.count, bvh.split,
                     bvh.v0, bvh.e1, bvh.e2, bvh.index, t)
    return np.where(np.isfinite(t), np.minimum(t / depth_m, 1.0), 1.0).reshape(oc.height, oc.width)


def to_d24(depth: np.ndarray) -> np.ndarray:
    """float depth in [0, 1] -> D24 codes ``rint(z D24_MAX)`` (uint32)."""
    return np.rint(np.clip(np.asarray(depth, np.float64), 0.0, 1.0) * D24_MAX).astype(np.uint32)


def _neighbourhood(a: np.ndarray, reduce) -> np.ndarray:
    p = np.pad(a, 1, mode="edge")
    h, w = a.shape
    views = [p[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)]
    return reduce.reduce(np.stack(views), axis=0)


def min_max_map(shadow_map_d24: np.ndarray, block_texels: int = DEFAULT_BLOCK_TEXELS) -> MinMaxMap:
    """The dilated min/max map of a (S, S) D24 map, blocks of ``block_texels`` (which divides S)."""
    m = _check_map("min/max map", shadow_map_d24)
    s = m.shape[0]
    if not (isinstance(block_texels, int) and not isinstance(block_texels, bool)
            and 1 <= block_texels <= s and s % block_texels == 0):
        raise GpusimError(f"min/max map: block_texels = {block_texels!r} must divide the map size {s}")
    n = s // block_texels
    blocks = m.astype(np.uint32).reshape(n, block_texels, n, block_texels)
    lo = blocks.min(axis=(1, 3))
    hi = blocks.max(axis=(1, 3))
    return MinMaxMap(_neighbourhood(lo, np.minimum), _neighbourhood(hi, np.maximum), block_texels, s)


def classify(minmax: MinMaxMap, u: np.ndarray, v: np.ndarray, ref: np.ndarray,
             taps: int = 1) -> np.ndarray:
    """int8 ``FULLY_LIT`` / ``FULLY_SHADOWED`` / ``PARTIAL`` per receiver, from the min/max texel
    holding (``u``, ``v``)."""
    _check_taps(taps)
    if minmax.block_texels < math.ceil(taps / 2):
        raise GpusimError(f"min/max map: blocks of {minmax.block_texels} texels do not cover a "
                          f"{taps}x{taps}-tap PCF footprint (need >= {math.ceil(taps / 2)})")
    n = minmax.min_d24.shape[0]
    u, v, ref = (np.asarray(a, np.float64) for a in (u, v, ref))
    bi = np.clip(np.floor(u * minmax.map_texels).astype(np.int64) // minmax.block_texels, 0, n - 1)
    bj = np.clip(np.floor(v * minmax.map_texels).astype(np.int64) // minmax.block_texels, 0, n - 1)
    lo = minmax.min_d24[bj, bi].astype(np.float64) / D24_MAX
    hi = minmax.max_d24[bj, bi].astype(np.float64) / D24_MAX
    out = np.full(np.broadcast(u, v, ref).shape, PARTIAL, np.int8)
    out[ref <= lo] = FULLY_LIT
    out[ref > hi] = FULLY_SHADOWED
    return out
