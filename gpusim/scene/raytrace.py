"""Brute-force ray-traced ambient obscurance: the reference the screen-space AO is judged against.

For each pixel of a G-buffer, ``rays`` hemisphere rays of length ``radius_m`` (world units, the
SSAO's ``radius``) are cast from the visible surface point against the scene's triangles, and the
fraction that reaches ``radius_m`` without a hit is returned: an obscurance with a step falloff
at the SSAO's radius (1 on an open plane, 0 when every direction is blocked within the radius).

- Geometry: ``gpusim.scene.tessellate.triangulate``, so the tracer sees exactly the triangles the
  rasterizer drew (spheres and cylinders as their facets, an infinite plane as the camera's
  square; both functions are public and imported, not copied), held in a BVH (binned SAH splits,
  16 bins, an object median where SAH cannot split; 4 triangles a leaf: ``gpusim.scene.bvh``)
  and traversed near child first for any hit (an occlusion ray stops at the first one).

  At 320x180 with 64 rays a pixel a built-in scene takes about 1-2 s on two cores.
- Surface point (``surface="geometry"``, the default): the pixel-centre ray intersected with the
  plane of the triangle the rasterizer kept at that pixel, with that triangle's face normal
  turned to the camera: exact, free of D24 quantisation (one code is about 10 cm at 400 m in the
  corridor, on the order of the radius), and the triangle itself is skipped by its rays. If that plane
  point is farther than ``max(1e-3 d, 4 D24 steps)`` from the D24 depth ``d`` (a grazing or
  snapped-edge pixel), the D24 point is used. ``surface="gbuffer"``: what the SSAO sees: the point
  reconstructed from the D24 depth and the camera (offset two D24 steps along the normal), and
  the decoded unorm8 view normal, tilted by up to about 1/255 rad, so rays that close to the
  horizon can hit the pixel's own surface (an open plane reads about 0.998, not 1).
- Directions: cosine-weighted (``sampling="cosine"``, the default: the AO of a Lambertian
  receiver) or uniform over the hemisphere. The ``rays`` points are a Fibonacci lattice on the
  unit square (stratified for any count), Cranley-Patterson shifted per pixel by a seeded
  generator (the shift belongs to the pixel, so a static pixel keeps its directions from frame
  to frame), and mapped to the hemisphere; the result is a pure function of inputs and seed.
- Sky pixels (D24 clear) get 1: nothing to occlude, and never NaN.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gpusim.shader.jit import njit, prange

from gpusim.errors import GpusimError
from gpusim.scene.format import Camera, Scene
from gpusim.scene.gbuffer import D24_MAX, GBuffer
from gpusim.scene.raster import rasterize
from gpusim.scene.bvh import Bvh, build_bvh
from gpusim.scene.tessellate import triangulate

SAMPLINGS = ("cosine", "uniform")
SURFACES = ("geometry", "gbuffer")
MAX_RAYS = 4096
STACK_DEPTH = 128
"""Entries of the node stack ``ray_hit`` is given (each ray kernel allocates one per ray)."""
_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)


@dataclass(frozen=True, eq=False)
class ReferenceAO:
    """The ray-traced obscurance of a G-buffer's pixels and the surface it was traced from.

    ``unoccluded``: (H, W) float32, fraction of rays unblocked within ``radius_m`` (sky: 1).
    ``position_m`` and ``normal``: (H, W, 3) float64 world-space ray origins (before the
    self-intersection offset) and unit normals (sky: 0). ``view_depth_m``: (H, W) view-space z
    of the position (sky: far). ``triangle``: (H, W) int32 triangle kept by the rasterizer (-1:
    sky)."""

    unoccluded: np.ndarray
    sky: np.ndarray
    position_m: np.ndarray
    normal: np.ndarray
    view_depth_m: np.ndarray
    triangle: np.ndarray
    radius_m: float
    rays: int
    sampling: str
    surface: str
    seed: int


@njit(cache=True, inline="always")
def _slab_entry(node, ox, oy, oz, ix, iy, iz, lo, hi):
    """(t near, t far) of the ray ``o + t d`` (``i`` = 1 / d) through node ``node``'s box."""
    t0 = (lo[node, 0] - ox) * ix
    t1 = (hi[node, 0] - ox) * ix
    tn, tf = min(t0, t1), max(t0, t1)
    t0 = (lo[node, 1] - oy) * iy
    t1 = (hi[node, 1] - oy) * iy
    tn, tf = max(tn, min(t0, t1)), min(tf, max(t0, t1))
    t0 = (lo[node, 2] - oz) * iz
    t1 = (hi[node, 2] - oz) * iz
    return max(tn, min(t0, t1)), min(tf, max(t0, t1))


@njit(cache=True, inline="always")
def _triangle_t(k, ox, oy, oz, dx, dy, dz, v0, e1, e2):
    """``t`` where the ray ``o + t d`` meets triangle ``k`` (Moller-Trumbore, edges included),
    NaN where it misses it or runs parallel to its plane."""
    ax, ay, az = e1[k, 0], e1[k, 1], e1[k, 2]
    bx, by, bz = e2[k, 0], e2[k, 1], e2[k, 2]
    px = dy * bz - dz * by
    py = dz * bx - dx * bz
    pz = dx * by - dy * bx
    det = ax * px + ay * py + az * pz
    if det == 0.0:
        return np.nan
    inv = 1.0 / det
    sx, sy, sz = ox - v0[k, 0], oy - v0[k, 1], oz - v0[k, 2]
    u = (sx * px + sy * py + sz * pz) * inv
    if u < 0.0 or u > 1.0:
        return np.nan
    qx = sy * az - sz * ay
    qy = sz * ax - sx * az
    qz = sx * ay - sy * ax
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return np.nan
    return (bx * qx + by * qy + bz * qz) * inv


@njit(cache=True)
def ray_hit(ox, oy, oz, dx, dy, dz, tmax, skip, from_surface, lo, hi, child, first, count, split,
            v0, e1, e2, index, stack):
    """The BVH traversal every ray of the package takes (near child first, boxes beyond the
    best hit skipped): the smallest ``t`` in [0, tmax] where ``o + t d`` meets a triangle
    other than the one whose original index is ``skip`` (-1: none), ``inf`` if none.
    ``from_surface``: a ray leaving a surface point (an AO ray), where ``t = 0`` is that
    surface, so a hit needs ``t > 0`` and the first hit found ends the search (whether it is
    blocked is all that is asked); otherwise the nearest hit (a shadow map's depth)."""
    ix = 1.0 / dx if dx != 0.0 else 1e300
    iy = 1.0 / dy if dy != 0.0 else 1e300
    iz = 1.0 / dz if dz != 0.0 else 1e300
    best = np.inf
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        tn, tf = _slab_entry(node, ox, oy, oz, ix, iy, iz, lo, hi)
        if tf < max(tn, 0.0) or tn > min(tmax, best):
            continue
        c = count[node]
        if c == 0:
            a = split[node]
            d = dx if a == 0 else (dy if a == 1 else dz)
            near = child[node] if d >= 0.0 else child[node] + 1
            stack[sp] = 2 * child[node] + 1 - near
            stack[sp + 1] = near
            sp += 2
            continue
        for k in range(first[node], first[node] + c):
            if index[k] == skip:
                continue
            t = _triangle_t(k, ox, oy, oz, dx, dy, dz, v0, e1, e2)
            if not (t <= tmax and t < best and (t > 0.0 or (t == 0.0 and not from_surface))):
                continue
            if from_surface:
                return t
            best = t
    return best


@njit(cache=True, parallel=True)
def _trace_kernel(points, normals, offsets, skip, lattice, shifts, cosine, radius, lo, hi, child,
                  first, count, split, v0, e1, e2, index, out):
    n_rays = lattice.shape[0]
    for p in prange(points.shape[0]):
        stack = np.empty(STACK_DEPTH, np.int64)
        nx, ny, nz = normals[p, 0], normals[p, 1], normals[p, 2]
        sign = 1.0 if nz >= 0.0 else -1.0
        a = -1.0 / (sign + nz)
        b = nx * ny * a
        tx, ty, tz = 1.0 + sign * nx * nx * a, sign * b, -sign * nx
        bx, by, bz = b, sign + ny * ny * a, -ny
        ox = points[p, 0] + offsets[p] * nx
        oy = points[p, 1] + offsets[p] * ny
        oz = points[p, 2] + offsets[p] * nz
        free = 0
        for k in range(n_rays):
            u1 = lattice[k, 0] + shifts[p, 0]
            u1 -= math.floor(u1)
            u2 = lattice[k, 1] + shifts[p, 1]
            u2 -= math.floor(u2)
            phi = 2.0 * math.pi * u2
            if cosine:
                r = math.sqrt(u1)
                lz = math.sqrt(max(0.0, 1.0 - u1))
            else:
                lz = 1.0 - u1
                r = math.sqrt(max(0.0, 1.0 - lz * lz))
            lx, ly = r * math.cos(phi), r * math.sin(phi)
            dx = lx * tx + ly * bx + lz * nx
            dy = lx * ty + ly * by + lz * ny
            dz = lx * tz + ly * bz + lz * nz
            if ray_hit(ox, oy, oz, dx, dy, dz, radius, skip[p], True, lo, hi, child, first,
                       count, split, v0, e1, e2, index, stack) == np.inf:
                free += 1
        out[p] = free / n_rays


def _check(radius_m: float, rays: int, sampling: str) -> None:
    if not (isinstance(radius_m, (int, float)) and math.isfinite(radius_m) and radius_m > 0):
        raise GpusimError(f"ray-traced AO radius_m = {radius_m!r} must be a finite number > 0")
    if not (isinstance(rays, int) and 1 <= rays <= MAX_RAYS):
        raise GpusimError(f"ray-traced AO rays = {rays!r} must be an integer in [1, {MAX_RAYS}]")
    if sampling not in SAMPLINGS:
        raise GpusimError(f"ray-traced AO sampling {sampling!r} is not one of "
                          f"{', '.join(SAMPLINGS)}")


def direction_lattice(rays: int) -> np.ndarray:
    """(rays, 2) points of the unit square: the Fibonacci lattice
    ``((k + 1/2) / rays, k phi mod 1)``, phi the golden ratio's fractional part."""
    k = np.arange(rays, dtype=np.float64)
    return np.stack([(k + 0.5) / rays, np.mod(k * _GOLDEN, 1.0)], axis=1)


def trace_unoccluded(bvh: Bvh, points_m: np.ndarray, normals: np.ndarray, radius_m: float,
                     rays: int = 64, sampling: str = "cosine", seed: int = 0,
                     offsets_m: np.ndarray | None = None, skip: np.ndarray | None = None,
                     shifts: np.ndarray | None = None) -> np.ndarray:
    """Fraction of ``rays`` hemisphere rays around each unit normal that travel ``radius_m``
    from its point without a hit: (N,) float64 for (N, 3) ``points_m``/``normals``.

    Rays start ``offsets_m`` (default ``1e-6 radius_m + 1e-9 |p|``) along the normal and ignore
    triangle ``skip`` (original index, -1: none), both against self-intersection. Point ``i``
    shifts the lattice by ``shifts[i]`` (default: row ``i`` of ``default_rng(seed).random((N,
    2))``): the same inputs and seed give the same answer."""
    _check(radius_m, rays, sampling)
    pts = np.ascontiguousarray(points_m, np.float64).reshape(-1, 3)
    nrm = np.ascontiguousarray(normals, np.float64).reshape(-1, 3)
    if nrm.shape != pts.shape:
        raise GpusimError(f"ray-traced AO: {len(nrm)} normals for {len(pts)} points")
    if not (np.isfinite(pts).all() and np.isfinite(nrm).all()):
        raise GpusimError("ray-traced AO: points and normals must be finite")
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    if len(nrm) and length.min() == 0.0:
        raise GpusimError("ray-traced AO: a normal has zero length")
    nrm = nrm / np.where(length > 0.0, length, 1.0)
    n = len(pts)
    if offsets_m is None:
        offsets_m = 1e-6 * radius_m + 1e-9 * np.linalg.norm(pts, axis=1)
    offsets_m = np.ascontiguousarray(np.broadcast_to(offsets_m, (n,)), np.float64)
    skip = np.full(n, -1, np.int64) if skip is None else np.ascontiguousarray(
        np.broadcast_to(skip, (n,)), np.int64)
    if shifts is None:
        shifts = np.random.default_rng(seed).random((n, 2))
    shifts = np.ascontiguousarray(shifts, np.float64).reshape(n, 2)
    out = np.empty(n, np.float64)
    if n:
        _trace_kernel(pts, nrm, offsets_m, skip, direction_lattice(rays), shifts,
                      sampling == "cosine", float(radius_m), bvh.lo, bvh.hi, bvh.child, bvh.first,
                      bvh.count, bvh.split, bvh.v0, bvh.e1, bvh.e2, bvh.index, out)
    return out


def pixel_rays(camera: Camera) -> np.ndarray:
    """(H, W, 3) world-space directions through the pixel centres, scaled to view z = 1."""
    i = (np.arange(camera.width) + 0.5) / camera.width * 2.0 - 1.0
    j = 1.0 - (np.arange(camera.height) + 0.5) / camera.height * 2.0
    vx = np.broadcast_to(i[None, :] / camera.x_scale, (camera.height, camera.width))
    vy = np.broadcast_to(j[:, None] / camera.y_scale, (camera.height, camera.width))
    view = np.stack([vx, vy, np.ones_like(vx)], axis=-1)
    return view @ camera.basis()


def d24_step_m(camera: Camera, view_depth_m: np.ndarray) -> np.ndarray:
    """View-depth size of one D24 code at each depth d: ``d^2 (far - near) / (far near) /
    D24_MAX``."""
    return view_depth_m ** 2 * (camera.far - camera.near) / (camera.far * camera.near) / D24_MAX


def reference_ao(scene: Scene, gbuffer: GBuffer, radius_m: float, rays: int = 64,
                 sampling: str = "cosine", surface: str = "geometry", seed: int = 0,
                 bvh: Bvh | None = None) -> ReferenceAO:
    """The ray-traced obscurance of every pixel of ``gbuffer``, rendered from ``scene`` (its
    camera is ``gbuffer.camera``); ``bvh`` may be passed to reuse one built for that camera."""
    _check(radius_m, rays, sampling)
    if surface not in SURFACES:
        raise GpusimError(f"ray-traced AO surface {surface!r} is not one of {', '.join(SURFACES)}")
    cam = gbuffer.camera
    tris = triangulate(scene, cam)
    bvh = bvh or build_bvh(tris)
    eye = np.asarray(cam.position, np.float64)
    dirs = pixel_rays(cam)
    sky = gbuffer.sky
    vd = gbuffer.view_depth()
    pos = eye + vd[..., None] * dirs
    offsets = 2.0 * d24_step_m(cam, vd) + 1e-6 * radius_m
    basis = cam.basis()
    drawn = rasterize(cam, tris, scene.sky_color)
    if not np.array_equal(drawn.depth_d24, gbuffer.depth_d24):
        raise GpusimError(f"ray-traced AO: the G-buffer was not rendered from scene {scene.name!r}")
    triangle = drawn.triangle
    skip = np.full(sky.shape, -1, np.int64)
    if surface == "gbuffer":
        nrm = gbuffer.normal_view.astype(np.float64) @ basis
    else:
        tid = np.where(sky, 0, triangle)
        p = tris.positions[tid] if tris.count else np.zeros(sky.shape + (3, 3))
        face = np.cross(p[..., 1, :] - p[..., 0, :], p[..., 2, :] - p[..., 0, :])
        denom = np.einsum("hwc,hwc->hw", face, dirs)
        ok = ~sky & (np.abs(denom) > 1e-300)
        t = np.where(ok, np.einsum("hwc,hwc->hw", face, p[..., 0, :] - eye)
                     / np.where(ok, denom, 1.0), 0.0)
        ok &= np.abs(t - vd) <= np.maximum(1e-3 * vd, 4.0 * d24_step_m(cam, vd))
        pos = np.where(ok[..., None], eye + t[..., None] * dirs, pos)
        nrm = np.where(ok[..., None], face, gbuffer.normal_view.astype(np.float64) @ basis)
        offsets = np.where(ok, 1e-6 * radius_m + 1e-9 * np.linalg.norm(pos, axis=-1), offsets)
        skip = np.where(ok, triangle, -1).astype(np.int64)
        vd = np.where(ok, t, vd)
    length = np.linalg.norm(nrm, axis=-1, keepdims=True)
    toward_eye = -dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    nrm = np.where(length > 1e-12, nrm / np.where(length > 1e-12, length, 1.0), toward_eye)
    facing = np.einsum("hwc,hwc->hw", nrm, dirs)
    nrm = np.where((facing > 0.0)[..., None], -nrm, nrm)
    live = ~sky
    out = np.ones(sky.shape, np.float64)
    shifts = np.random.default_rng(seed).random(sky.shape + (2,))
    out[live] = trace_unoccluded(bvh, pos[live], nrm[live], radius_m, rays, sampling, seed,
                                 offsets[live], skip[live], shifts[live])
    zero = np.zeros_like(pos)
    return ReferenceAO(out.astype(np.float32), sky.copy(), np.where(live[..., None], pos, zero),
                       np.where(live[..., None], nrm, zero), np.where(live, vd, cam.far),
                       np.where(live, triangle, -1).astype(np.int32), float(radius_m), rays,
                       sampling, surface, seed)
