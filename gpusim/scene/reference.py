"""Independent references for the rasterizer, and how well it agrees with them.

The rasterizer (``gpusim/scene/raster.py``) snaps vertices to 1/256 pixel, evaluates exact
integer edge functions with the top-left rule and interpolates z/w on a plane. The references
here share none of that: they work in float64 on the unsnapped view-space triangles of the
rasterizer's own triangulation (``triangulate``, imported, so both see the same triangles).

- ``ray_cast``: brute force over every pixel centre and every triangle (Moeller-Trumbore), the
  nearest hit with ``near <= view depth <= far``: the view depth and the index of the triangle.
- ``reference_coverage``: per pixel centre, how many triangles contain it, by the signs of its
  edge values (the barycentric signs) against each triangle's projected screen-space polygon
  after clipping to the near and far planes in view space (inclusive: a centre exactly on an
  edge counts); and the distance from each centre to the nearest projected edge. A centre
  closer to an edge than the rasterizer's vertex snap may go either way, so only such pixels
  may differ.
- ``SNAP_PX``: how far the snap can move a vertex, ``sqrt(2) / 2**(SUBPIXEL_BITS + 1)`` =
  0.0028 px. An edge moves no farther than its ends, so a centre farther than that from every
  edge is inside the snapped triangle exactly when it is inside the true one: coverage may
  differ only within ``SNAP_PX`` of an edge.
- ``raster_agreement``: both references against ``rasterize`` on built-in scenes and on seeded
  random triangles, as ``Agreement`` records (what the report states).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from gpusim.shader.jit import njit

from gpusim.scene.format import Camera, load_scene
from gpusim.scene.gbuffer import D24_MAX
from gpusim.scene.raster import SUBPIXEL_BITS, RasterTargets, rasterize
from gpusim.scene.tessellate import Triangles, triangulate

SNAP_PX = math.sqrt(2.0) / (2 << SUBPIXEL_BITS)
RANDOM_SIZE = (96, 64)
RANDOM_SEED = 1
_MAX_POLY = 8  # a triangle clipped by two parallel planes has at most 5 vertices


def view_positions(camera: Camera, tris: Triangles) -> np.ndarray:
    """The (T, 3, 3) view-space vertices of world-space triangles (x right, y up, z forward)."""
    return (tris.positions - np.asarray(camera.position, np.float64)) @ camera.basis().T


def project(camera: Camera, view_pts: np.ndarray) -> np.ndarray:
    """Screen (x, y) in pixels (..., 2) of view-space points in front of the camera: pixel (i, j)
    has its centre at (i + 0.5, j + 0.5), row 0 at the top."""
    p = np.asarray(view_pts, np.float64)
    x = (camera.x_scale * p[..., 0] / p[..., 2] + 1.0) * 0.5 * camera.width
    y = (1.0 - camera.y_scale * p[..., 1] / p[..., 2]) * 0.5 * camera.height
    return np.stack([x, y], axis=-1)


def d24_codes(camera: Camera, view_depth: np.ndarray) -> np.ndarray:
    """The D24 code (int64) of view depths: ``z_ndc = kW + kZ / depth`` rounded to the nearest
    step, clamped to [0, D24_MAX] (infinite depth, a miss, is ``D24_MAX``)."""
    with np.errstate(divide="ignore"):
        z = np.clip(camera.kW + camera.kZ / np.asarray(view_depth, np.float64), 0.0, 1.0)
    return np.rint(z * D24_MAX).astype(np.int64)


@njit(cache=True)
def _ray_cast_kernel(view, x_scale, y_scale, near, far, depth, ids):
    """Every pixel-centre ray (origin at the eye, direction with z = 1, so the ray parameter is
    the view depth) against every triangle; ties keep the lowest index."""
    h, w = depth.shape
    for j in range(h):
        dy = (1.0 - (j + 0.5) / h * 2.0) / y_scale
        for i in range(w):
            dx = ((i + 0.5) / w * 2.0 - 1.0) / x_scale
            best = np.inf
            k = -1
            for t in range(view.shape[0]):
                v0 = view[t, 0]
                e1x, e1y, e1z = view[t, 1, 0] - v0[0], view[t, 1, 1] - v0[1], view[t, 1, 2] - v0[2]
                e2x, e2y, e2z = view[t, 2, 0] - v0[0], view[t, 2, 1] - v0[1], view[t, 2, 2] - v0[2]
                px, py, pz = dy * e2z - e2y, e2x - dx * e2z, dx * e2y - dy * e2x
                det = px * e1x + py * e1y + pz * e1z
                if det == 0.0:
                    continue
                inv = 1.0 / det
                tx, ty, tz = -v0[0], -v0[1], -v0[2]
                u = (tx * px + ty * py + tz * pz) * inv
                if not (u >= 0.0):
                    continue
                qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
                v = (dx * qx + dy * qy + qz) * inv
                if not (v >= 0.0 and u + v <= 1.0):
                    continue
                d = (e2x * qx + e2y * qy + e2z * qz) * inv
                if near <= d <= far and d < best:
                    best = d
                    k = t
            depth[j, i] = best
            ids[j, i] = k


def ray_cast(camera: Camera, view_tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Brute force: the nearest triangle hit (Moeller-Trumbore, float64) by the ray through each
    pixel centre, with ``near <= view depth <= far``. Returns (view depth, inf on a miss;
    triangle index, -1 on a miss), each (H, W); equal depths keep the lower index."""
    depth = np.empty((camera.height, camera.width))
    ids = np.empty((camera.height, camera.width), np.int64)
    vt = np.ascontiguousarray(np.asarray(view_tris, np.float64).reshape(-1, 3, 3))
    _ray_cast_kernel(vt, camera.x_scale, camera.y_scale, camera.near, camera.far, depth, ids)
    return depth, ids


@njit(cache=True)
def _clip_z(src, n, dst, z, keep_above):
    """Sutherland-Hodgman of the view-space polygon ``src[:n]`` against the plane ``z``."""
    m = 0
    for a in range(n):
        b = (a + 1) % n
        da = src[a, 2] - z if keep_above else z - src[a, 2]
        db = src[b, 2] - z if keep_above else z - src[b, 2]
        if da >= 0.0:
            for c in range(3):
                dst[m, c] = src[a, c]
            m += 1
        if (da >= 0.0) != (db >= 0.0):
            s = da / (da - db)
            for c in range(3):
                dst[m, c] = src[a, c] + s * (src[b, c] - src[a, c])
            m += 1
    return m


@njit(cache=True)
def _coverage_kernel(view, x_scale, y_scale, near, far, count, dist2):
    """Per triangle: clip to [near, far], project, lower ``dist2`` (squared distance to the
    nearest edge) at every centre, and count the centres of its bounding box that no edge of the
    (convex) polygon has on its outer side."""
    h, w = count.shape
    poly = np.empty((_MAX_POLY, 3))
    tmp = np.empty((_MAX_POLY, 3))
    sx = np.empty(_MAX_POLY)
    sy = np.empty(_MAX_POLY)
    for t in range(view.shape[0]):
        for k in range(3):
            for c in range(3):
                poly[k, c] = view[t, k, c]
        n = _clip_z(poly, 3, tmp, near, True)
        n = _clip_z(tmp, n, poly, far, False)
        if n < 3:
            continue
        x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
        for k in range(n):
            sx[k] = (x_scale * poly[k, 0] / poly[k, 2] + 1.0) * 0.5 * w
            sy[k] = (1.0 - y_scale * poly[k, 1] / poly[k, 2]) * 0.5 * h
            x0, x1, y0, y1 = min(x0, sx[k]), max(x1, sx[k]), min(y0, sy[k]), max(y1, sy[k])
        area2 = 0.0
        for k in range(n):
            area2 += sx[k] * sy[(k + 1) % n] - sx[(k + 1) % n] * sy[k]
        for k in range(n):
            ax, ay = sx[k], sy[k]
            bx, by = sx[(k + 1) % n] - ax, sy[(k + 1) % n] - ay
            ll = bx * bx + by * by
            for j in range(h):
                cy = j + 0.5 - ay
                for i in range(w):
                    cx = i + 0.5 - ax
                    s = (cx * bx + cy * by) / ll if ll > 0.0 else 0.0
                    s = min(max(s, 0.0), 1.0)
                    ex, ey = cx - s * bx, cy - s * by
                    dist2[j, i] = min(dist2[j, i], ex * ex + ey * ey)
        if area2 == 0.0:
            continue
        sign = 1.0 if area2 > 0.0 else -1.0
        i0 = max(int(math.floor(max(x0, -1.0) - 0.5)), 0)
        i1 = min(int(math.ceil(min(x1, w + 1.0) - 0.5)), w - 1)
        j0 = max(int(math.floor(max(y0, -1.0) - 0.5)), 0)
        j1 = min(int(math.ceil(min(y1, h + 1.0) - 0.5)), h - 1)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                inside = True
                for k in range(n):
                    ax, ay = sx[k], sy[k]
                    e = (sx[(k + 1) % n] - ax) * (j + 0.5 - ay) - (sy[(k + 1) % n] - ay) * (i + 0.5 - ax)
                    if sign * e < 0.0:
                        inside = False
                        break
                if inside:
                    count[j, i] += 1


@dataclass(frozen=True, eq=False)
class Coverage:
    """The reference coverage of a set of triangles: ``count`` (H, W) int32, the number of
    triangles whose near/far-clipped projection contains each pixel centre (what the
    rasterizer's ``fragments`` should be), and ``edge_px`` (H, W) float64, the distance in pixels
    from each centre to the nearest projected edge (clip edges included; inf with no triangle)."""

    count: np.ndarray
    edge_px: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        return self.count > 0


def reference_coverage(camera: Camera, view_tris: np.ndarray) -> Coverage:
    """Coverage of view-space triangles by a float64 point-in-polygon test at each pixel centre:
    each triangle is clipped to ``near <= z <= far`` in view space, projected without snapping,
    and contains a centre when no edge value has the opposite sign to the polygon's area (a
    centre on an edge counts; a polygon of zero area covers nothing)."""
    count = np.zeros((camera.height, camera.width), np.int32)
    dist2 = np.full((camera.height, camera.width), np.inf)
    vt = np.ascontiguousarray(np.asarray(view_tris, np.float64).reshape(-1, 3, 3))
    _coverage_kernel(vt, camera.x_scale, camera.y_scale, camera.near, camera.far, count, dist2)
    return Coverage(count, np.sqrt(dist2))


def random_triangles(rng: np.random.Generator, camera: Camera, count: int) -> np.ndarray:
    """``count`` view-space triangles (count, 3, 3) of a few to a few thousand pixels, each inside
    the view frustum (no clipping): vertices at NDC ``|x|, |y| <= 0.99`` around a random centre
    and view depths uniform in [0.5, 50]."""
    out = np.empty((count, 3, 3))
    for k in range(count):
        centre = rng.uniform(-0.7, 0.7, 2)
        ndc = np.clip(centre + rng.normal(0.0, rng.uniform(0.05, 0.5), (3, 2)), -0.99, 0.99)
        w = rng.uniform(0.5, 50.0, 3)
        out[k] = np.stack([ndc[:, 0] * w / camera.x_scale, ndc[:, 1] * w / camera.y_scale, w], axis=-1)
    return out


def view_triangles(camera: Camera, view_tris: np.ndarray, material: int = 1) -> Triangles:
    """World-space ``Triangles`` (flat normals, grey) for view-space triangles of ``camera``."""
    vt = np.asarray(view_tris, np.float64).reshape(-1, 3, 3)
    n = np.cross(vt[:, 1] - vt[:, 0], vt[:, 2] - vt[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    basis = camera.basis()
    normals = np.repeat((n @ basis)[:, None], 3, axis=1)
    return Triangles(np.asarray(camera.position) + vt @ basis, normals,
                     np.full(len(vt), material, np.uint8), np.full((len(vt), 3), 0.5, np.float32))


@dataclass(frozen=True)
class Agreement:
    """How ``rasterize`` agrees with the references on one case.

    Coverage (``reference_coverage``): on a scene, the pixels whose fragment count (triangles
    rasterized into the pixel, before the depth test) differs from the reference's count; on
    ``random``, the (triangle, pixel) pairs that differ, each triangle drawn alone.
    ``fragments`` is the reference's total of covered (triangle, pixel) pairs, and
    ``mismatch_edge_px`` the largest distance from a mismatched pixel centre to the nearest
    projected edge (0 with no mismatch), at most ``SNAP_PX`` (see the module docstring).

    Depth (``ray_cast``, everything drawn together): ``depth_pixels`` where both pick the same
    triangle and the max and mean absolute difference of their D24 codes there;
    ``triangle_differs``, the pixels both cover with a different triangle, and
    ``differs_edge_px``, the largest distance from such a centre to the nearest projected edge
    (0 with none): within ``SNAP_PX`` it is the snap deciding an edge pixel, farther out a depth
    tie (coplanar or touching surfaces), not a coverage error.

    ``references_differ``: the pixels where the two references, which share no code, disagree
    on whether anything covers the centre.
    """

    scene: str
    width: int
    height: int
    triangles: int
    fragments: int
    coverage_mismatches: int
    mismatch_edge_px: float
    depth_pixels: int
    depth_max_d24: int
    depth_mean_d24: float
    triangle_differs: int
    differs_edge_px: float
    references_differ: int

    @property
    def pixels(self) -> int:
        return self.width * self.height

    def to_json(self) -> dict:
        return {**asdict(self), "pixels": self.pixels}


def _depth_figures(camera: Camera, rt: RasterTargets, view: np.ndarray, cov: Coverage) -> dict:
    t, ids = ray_cast(camera, view)
    same = (rt.triangle == ids) & (ids >= 0)
    differs = (rt.triangle >= 0) & (ids >= 0) & (rt.triangle != ids)
    err = np.abs(rt.depth_d24.astype(np.int64) - d24_codes(camera, t))[same]
    return {"depth_pixels": int(same.sum()), "depth_max_d24": int(err.max(initial=0)),
            "depth_mean_d24": float(err.mean()) if err.size else 0.0,
            "triangle_differs": int(differs.sum()),
            "differs_edge_px": float(cov.edge_px[differs].max(initial=0.0)),
            "references_differ": int((cov.covered != (ids >= 0)).sum())}


def scene_agreement(name: str, width: int = 96, height: int = 54) -> Agreement:
    """The references against ``rasterize`` on a scene (a name or path) at ``width`` x ``height``."""
    scene = load_scene(name)
    camera = scene.camera.resized(width, height)
    tris = triangulate(scene, camera)
    view = view_positions(camera, tris)
    cov = reference_coverage(camera, view)
    rt = rasterize(camera, tris)
    differ = rt.fragments != cov.count
    return Agreement(scene.name, width, height, tris.count, int(cov.count.sum()), int(differ.sum()),
                     float(cov.edge_px[differ].max(initial=0.0)),
                     **_depth_figures(camera, rt, view, cov))


def random_agreement(count: int = 150, width: int = RANDOM_SIZE[0], height: int = RANDOM_SIZE[1],
                     seed: int = RANDOM_SEED) -> Agreement:
    """The references against ``rasterize`` on ``count`` seeded ``random_triangles`` seen by a
    camera at the origin looking down +z (60 degrees, near 0.1, far 100)."""
    camera = Camera((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0), 60.0, 0.1, 100.0, width, height)
    view = random_triangles(np.random.default_rng(seed), camera, count)
    fragments = differ = 0
    edge = 0.0
    for k in range(count):
        cov = reference_coverage(camera, view[k:k + 1])
        mask = (rasterize(camera, view_triangles(camera, view[k:k + 1])).triangle >= 0) != cov.covered
        fragments += int(cov.count.sum())
        differ += int(mask.sum())
        edge = max(edge, float(cov.edge_px[mask].max(initial=0.0)))
    rt = rasterize(camera, view_triangles(camera, view))
    return Agreement("random", width, height, count, fragments, differ, edge,
                     **_depth_figures(camera, rt, view, reference_coverage(camera, view)))


def raster_agreement(scenes=("boxes", "corridor", "foliage"), width: int = 96, height: int = 54,
                     random: int = 150) -> list[Agreement]:
    """One ``Agreement`` per scene at ``width`` x ``height``, then (unless ``random`` is 0) the
    ``random`` case of that many triangles at ``RANDOM_SIZE``. A few seconds in all."""
    out = [scene_agreement(name, width, height) for name in scenes]
    if random:
        out.append(random_agreement(random))
    return out
