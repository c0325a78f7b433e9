"""A scene to a G-buffer: triangulate, project, clip, rasterize with a depth test.

Conventions (D3D-style):

- View space: x right, y up, z forward; the camera looks down +z and ``view_depth`` is z.
- Clip space: ``x_c = x_scale x``, ``y_c = y_scale y``, ``z_c = kW z + kZ``, ``w_c = z``, so
  ``z_ndc = kW + kZ / view_depth`` is 0 at near and 1 at far.
- Clipping: triangles are clipped in homogeneous space against the near plane (``z_c >= 0``), the
  far plane (``z_c <= w_c``) and a guard band ``|x_c|, |y_c| <= GUARD_BAND * w_c`` that keeps
  fixed-point screen coordinates small. An intersection is always computed from the inside
  vertex to the outside one, so an edge two triangles share is clipped to the same point in both.
- Screen: pixel (i, j) has its centre at (i + 0.5, j + 0.5), row 0 at the top (y_ndc = +1).
  Vertices snap to ``1 / 2**SUBPIXEL_BITS`` pixel (D3D10's 8 bits); edge functions are exact
  int64, and a pixel centre on an edge belongs to the triangle for which that edge is a top edge
  (horizontal, interior below) or a left edge: the top-left fill rule, so a shared edge is drawn
  once, with no gap and no double coverage.
- Interpolation: depth ``z/w`` is affine in screen space and interpolated linearly (that is what
  makes it perspective-correct), on the plane through the unsnapped vertices so the stored depth
  is that of the true surface at the pixel centre (clamped to the vertices' depth range);
  normals are interpolated perspective-correctly (through 1/w, with barycentrics from the
  snapped edge functions, so always in [0, 1]) and renormalised. Triangles are drawn
  double-sided; a back-facing triangle's normal is flipped to face the camera.
- Depth: the fragment's z is rounded to its D24 code and tested LESS against the D24 buffer,
  which is cleared to ``D24_MAX``; ties keep the first-drawn surface (scene order).

One kernel (``_raster_kernel``) serves the G-buffer (double-sided, every attribute written) and
the geometry draws of ``gpusim.draws.geometry_draw`` (depth, winner and fragment count only; faces
culled by their clip-space winding; perspective or orthographic through its view-to-clip map).

The triangles come from ``gpusim.scene.tessellate`` (``triangulate``: a scene's objects as
world-space triangles in draw order).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gpusim.shader.jit import njit

from gpusim.scene.format import Camera, Scene, load_scene
from gpusim.scene.gbuffer import D24_MAX, GBuffer
from gpusim.scene.tessellate import Triangles, triangulate
from gpusim.shader.formats import get_format

GUARD_BAND = 4.0
SUBPIXEL_BITS = 8
_ARGB8 = get_format("A8R8G8B8")
_D24_MAX_F = float(D24_MAX)
_UNORM_LUT = _ARGB8.dequantize(np.arange(256, dtype=np.uint8))
_SIGNED_LUT = _UNORM_LUT * np.float32(2.0) - np.float32(1.0)
_NV = 7  # clip-space vertex: x_c, y_c, z_c, w_c, then the view-space normal


@dataclass(frozen=True, eq=False)
class RasterTargets:
    """What the rasterizer writes: D24 depth, the A8R8G8B8 codes (uint8, H x W x 3) of the
    encoded normal ``n * 0.5 + 0.5`` and of the albedo, material ids, the index of the triangle
    that won each pixel (-1: none) and the number of fragments rasterized into each pixel
    (before the depth test: the overdraw)."""

    depth_d24: np.ndarray
    normal_code: np.ndarray
    albedo_code: np.ndarray
    material: np.ndarray
    triangle: np.ndarray
    fragments: np.ndarray


@njit(cache=True)
def _unorm8_signed(v):
    """The unorm8 code of ``v * 0.5 + 0.5`` (round half to even, as ``Format.quantize``)."""
    return np.uint8(np.rint(min(max(v * 0.5 + 0.5, 0.0), 1.0) * 255.0))


@njit(cache=True)
def _decode(codes, lut, out):
    flat_in = codes.reshape(-1)
    flat_out = out.reshape(-1)
    for k in range(flat_in.size):
        flat_out[k] = lut[flat_in[k]]


@njit(cache=True)
def _plane_distance(v, k, g):
    if k == 0:
        return v[2]
    if k == 1:
        return v[3] - v[2]
    if k == 2:
        return g * v[3] + v[0]
    if k == 3:
        return g * v[3] - v[0]
    if k == 4:
        return g * v[3] + v[1]
    return g * v[3] - v[1]


@njit(cache=True)
def _clip_against(src, n, dst, k, g):
    """Sutherland-Hodgman against plane k; intersections run from the inside vertex out."""
    m = 0
    for i in range(n):
        a = src[i]
        b = src[(i + 1) % n]
        da = _plane_distance(a, k, g)
        db = _plane_distance(b, k, g)
        if da >= 0.0:
            dst[m, :] = a
            m += 1
        if (da >= 0.0) != (db >= 0.0):
            if da >= 0.0:
                t = da / (da - db)
                for c in range(_NV):
                    dst[m, c] = a[c] + t * (b[c] - a[c])
            else:
                t = db / (db - da)
                for c in range(_NV):
                    dst[m, c] = b[c] + t * (a[c] - b[c])
            m += 1
    return m


@njit(cache=True)
def _clip(poly, scratch, g):
    """Clip the triangle in ``poly[:3]``; the polygon ends in ``poly``, its vertex count returned."""
    inside_all = True
    for k in range(6):
        outside = 0
        for i in range(3):
            if _plane_distance(poly[i], k, g) < 0.0:
                outside += 1
        if outside == 3:
            return 0
        if outside > 0:
            inside_all = False
    if inside_all:
        return 3
    n = 3
    src, dst = poly, scratch
    for k in range(6):
        n = _clip_against(src, n, dst, k, g)
        if n < 3:
            return 0
        src, dst = dst, src
    return n  # six swaps: the result is back in poly


@njit(cache=True)
def _span(r, dx, bias, lo, hi):
    """Narrow [lo, hi] to the pixel steps k where the edge value ``r + k dx`` is >= ``bias``
    (exact integer bounds, so a row's covered span is found without testing each pixel)."""
    if dx > 0:
        lo = max(lo, -((r - bias) // dx))
    elif dx < 0:
        hi = min(hi, (r - bias) // -dx)
    elif r < bias:
        hi = lo - 1
    return lo, hi


@njit(cache=True)
def _draw_triangle(va, vb, vc, flip, tri_id, mat, alb, width, height, sub, attributes, depth,
                   normal, albedo, material, winner, fragments):
    """Rasterize one clipped clip-space triangle with the top-left rule and a LESS D24 test;
    ``attributes`` False writes depth, winner and fragments only (no normal, albedo, material)."""
    half = sub // 2
    limit = 4.0 * (width + height)
    xs = np.empty(3, np.int64)
    ys = np.empty(3, np.int64)
    fx = np.empty(3)
    fy = np.empty(3)
    zs = np.empty(3)
    qs = np.empty(3)
    verts = (va, vb, vc)
    for i in range(3):
        v = verts[i]
        w = v[3]
        if not (w > 0.0):
            return
        q = 1.0 / w
        sx = min(max((v[0] * q + 1.0) * 0.5 * width, -limit), limit)
        sy = min(max((1.0 - v[1] * q) * 0.5 * height, -limit), limit)
        xs[i] = np.int64(np.floor(sx * sub + 0.5))
        ys[i] = np.int64(np.floor(sy * sub + 0.5))
        fx[i] = sx
        fy[i] = sy
        zs[i] = min(max(v[2] * q, 0.0), 1.0)
        qs[i] = q
    area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0])
    if area == 0:
        return
    o1, o2 = 1, 2
    if area < 0:
        o1, o2 = 2, 1
        area = -area
    X0, Y0 = xs[0], ys[0]
    X1, Y1 = xs[o1], ys[o1]
    X2, Y2 = xs[o2], ys[o2]
    n0, n1, n2 = verts[0], verts[o1], verts[o2]
    z0, z1, z2 = zs[0], zs[o1], zs[o2]
    q0, q1, q2 = qs[0], qs[o1], qs[o2]
    # edge e_k is opposite vertex k: e0 = 1->2, e1 = 2->0, e2 = 0->1; bias 0 on top-left edges
    b0 = 0 if (Y2 - Y1 < 0 or (Y2 == Y1 and X2 > X1)) else 1
    b1 = 0 if (Y0 - Y2 < 0 or (Y0 == Y2 and X0 > X2)) else 1
    b2 = 0 if (Y1 - Y0 < 0 or (Y1 == Y0 and X1 > X0)) else 1
    i0 = max(-((half - min(X0, X1, X2)) // sub), 0)
    i1 = min((max(X0, X1, X2) - half) // sub, width - 1)
    j0 = max(-((half - min(Y0, Y1, Y2)) // sub), 0)
    j1 = min((max(Y0, Y1, Y2) - half) // sub, height - 1)
    if i0 > i1 or j0 > j1:
        return
    px = i0 * sub + half
    py = j0 * sub + half
    r0 = (X2 - X1) * (py - Y1) - (Y2 - Y1) * (px - X1)
    r1 = (X0 - X2) * (py - Y2) - (Y0 - Y2) * (px - X2)
    r2 = (X1 - X0) * (py - Y0) - (Y1 - Y0) * (px - X0)
    dx0, dx1, dx2 = -(Y2 - Y1) * sub, -(Y0 - Y2) * sub, -(Y1 - Y0) * sub
    dy0, dy1, dy2 = (X2 - X1) * sub, (X0 - X2) * sub, (X1 - X0) * sub
    inv_area = 1.0 / area
    # depth plane through the unsnapped positions (the true z/w at the pixel centre), clamped to
    # the vertices' range; a triangle with no unsnapped area uses the snapped barycentrics
    zlo, zhi = min(z0, z1, z2), max(z0, z1, z2)
    ex1, ey1, ez1 = fx[o1] - fx[0], fy[o1] - fy[0], z1 - z0
    ex2, ey2, ez2 = fx[o2] - fx[0], fy[o2] - fy[0], z2 - z0
    farea = ex1 * ey2 - ey1 * ex2
    plane = abs(farea) > 1e-9
    dzdx = (ez1 * ey2 - ez2 * ey1) / farea if plane else 0.0
    dzdy = (ez2 * ex1 - ez1 * ex2) / farea if plane else 0.0
    dmax = _D24_MAX_F
    for j in range(j0, j1 + 1):
        lo, hi = _span(r0, dx0, b0, 0, i1 - i0)
        lo, hi = _span(r1, dx1, b1, lo, hi)
        lo, hi = _span(r2, dx2, b2, lo, hi)
        w0, w1, w2 = r0 + lo * dx0, r1 + lo * dx1, r2 + lo * dx2
        for i in range(i0 + lo, i0 + hi + 1):
            fragments[j, i] += 1
            l0 = w0 * inv_area
            l1 = w1 * inv_area
            l2 = w2 * inv_area
            if plane:
                z = z0 + dzdx * (i + 0.5 - fx[0]) + dzdy * (j + 0.5 - fy[0])
            else:
                z = l0 * z0 + l1 * z1 + l2 * z2
            z = min(max(z, zlo), zhi)
            d = np.uint32(min(np.floor(z * dmax + 0.5), dmax))
            if d < depth[j, i]:
                depth[j, i] = d
                winner[j, i] = tri_id
                if not attributes:
                    w0 += dx0
                    w1 += dx1
                    w2 += dx2
                    continue
                a0, a1, a2 = l0 * q0, l1 * q1, l2 * q2
                s = a0 + a1 + a2
                nx = (a0 * n0[4] + a1 * n1[4] + a2 * n2[4]) / s
                ny = (a0 * n0[5] + a1 * n1[5] + a2 * n2[5]) / s
                nz = (a0 * n0[6] + a1 * n1[6] + a2 * n2[6]) / s
                length = math.sqrt(nx * nx + ny * ny + nz * nz)
                if length > 1e-30:
                    scale = flip / length
                    normal[j, i, 0] = _unorm8_signed(nx * scale)
                    normal[j, i, 1] = _unorm8_signed(ny * scale)
                    normal[j, i, 2] = _unorm8_signed(nz * scale)
                else:
                    normal[j, i, 0] = _unorm8_signed(0.0)
                    normal[j, i, 1] = _unorm8_signed(0.0)
                    normal[j, i, 2] = _unorm8_signed(-1.0)
                albedo[j, i, 0] = alb[0]
                albedo[j, i, 1] = alb[1]
                albedo[j, i, 2] = alb[2]
                material[j, i] = mat
            w0 += dx0
            w1 += dx1
            w2 += dx2
        r0 += dy0
        r1 += dy1
        r2 += dy2


@njit(cache=True)
def _raster_kernel(pos, nrm, mats, albs, proj, guard, sub, cull, attributes, depth, normal,
                   albedo, material, winner, fragments):
    """Draw view-space triangles ``pos``/``nrm`` (T, 3, 3) in order into the targets: the one
    kernel of the G-buffer (``rasterize``) and of geometry draws (``gpusim.draws.geometry_draw``).

    ``proj`` (8,) float64 maps view space to clip space: ``x_c = proj[0] x + proj[1]``,
    ``y_c = proj[2] y + proj[3]``, ``z_c = proj[4] z + proj[5]``, ``w_c = proj[6] z + proj[7]``
    (perspective: ``(x_scale, 0, y_scale, 0, kW, kZ, 1, 0)``; orthographic: ``w_c = 1``).
    ``cull`` 0 draws every triangle (the G-buffer's double-sided rule, normals flipped to face
    the camera); 1 culls back faces, 2 front faces: a triangle faces the camera when the
    determinant of its clip-space (x, y, w) rows, before clipping, is positive (the sign of its
    winding after projection; a triangle's parts left by the near plane share it); a
    determinant of 0 (edge-on) draws nothing when culling."""
    height, width = depth.shape
    poly = np.empty((16, _NV))
    scratch = np.empty((16, _NV))
    for t in range(pos.shape[0]):
        p = pos[t]
        e1x, e1y, e1z = p[1, 0] - p[0, 0], p[1, 1] - p[0, 1], p[1, 2] - p[0, 2]
        e2x, e2y, e2z = p[2, 0] - p[0, 0], p[2, 1] - p[0, 1], p[2, 2] - p[0, 2]
        fx = e1y * e2z - e1z * e2y
        fy = e1z * e2x - e1x * e2z
        fz = e1x * e2y - e1y * e2x
        if fx == 0.0 and fy == 0.0 and fz == 0.0:
            continue
        ns = 0.0
        for i in range(3):
            ns += fx * nrm[t, i, 0] + fy * nrm[t, i, 1] + fz * nrm[t, i, 2]
        if ns < 0.0:
            fx, fy, fz = -fx, -fy, -fz
        flip = -1.0 if fx * p[0, 0] + fy * p[0, 1] + fz * p[0, 2] > 0.0 else 1.0
        for i in range(3):
            poly[i, 0] = proj[0] * p[i, 0] + proj[1]
            poly[i, 1] = proj[2] * p[i, 1] + proj[3]
            poly[i, 2] = proj[4] * p[i, 2] + proj[5]
            poly[i, 3] = proj[6] * p[i, 2] + proj[7]
            poly[i, 4] = nrm[t, i, 0]
            poly[i, 5] = nrm[t, i, 1]
            poly[i, 6] = nrm[t, i, 2]
        if cull != 0:
            det = (poly[0, 0] * (poly[1, 1] * poly[2, 3] - poly[1, 3] * poly[2, 1])
                   - poly[0, 1] * (poly[1, 0] * poly[2, 3] - poly[1, 3] * poly[2, 0])
                   + poly[0, 3] * (poly[1, 0] * poly[2, 1] - poly[1, 1] * poly[2, 0]))
            if det == 0.0 or (cull == 1 and det < 0.0) or (cull == 2 and det > 0.0):
                continue
        n = _clip(poly, scratch, guard)
        for k in range(1, n - 1):
            _draw_triangle(poly[0], poly[k], poly[k + 1], flip, t, mats[t], albs[t], width,
                           height, sub, attributes, depth, normal, albedo, material, winner,
                           fragments)


def perspective_proj(camera: Camera) -> np.ndarray:
    """The kernel's view-to-clip map (``_raster_kernel``'s ``proj``) of a perspective camera."""
    return np.array([camera.x_scale, 0.0, camera.y_scale, 0.0, camera.kW, camera.kZ, 1.0, 0.0])


def rasterize(camera: Camera, tris: Triangles, clear_albedo=(0.0, 0.0, 0.0)) -> RasterTargets:
    """Draw world-space triangles through ``camera`` into fresh, cleared targets."""
    h, w = camera.height, camera.width
    basis = camera.basis()
    eye = np.asarray(camera.position, np.float64)
    pos = np.ascontiguousarray((tris.positions - eye) @ basis.T)
    nrm = np.ascontiguousarray(tris.normals @ basis.T)
    depth = np.full((h, w), D24_MAX, np.uint32)
    normal = np.full((h, w, 3), _ARGB8.quantize(0.5), np.uint8)
    albedo = np.empty((h, w, 3), np.uint8)
    albedo[:] = _ARGB8.quantize(np.asarray(clear_albedo, np.float32))
    material = np.zeros((h, w), np.uint8)
    winner = np.full((h, w), -1, np.int32)
    fragments = np.zeros((h, w), np.int32)
    _raster_kernel(pos, nrm, np.ascontiguousarray(tris.material, np.uint8),
                   _ARGB8.quantize(tris.albedo), perspective_proj(camera), GUARD_BAND,
                   1 << SUBPIXEL_BITS, 0, True, depth, normal, albedo, material, winner, fragments)
    return RasterTargets(depth, normal, albedo, material, winner, fragments)


def render(scene: Scene | str, width: int | None = None, height: int | None = None) -> GBuffer:
    """Rasterize a scene (or a scene name or path) into a G-buffer, optionally at another
    resolution than its camera's."""
    if isinstance(scene, str):
        scene = load_scene(scene)
    camera = scene.camera.resized(width, height)
    rt = rasterize(camera, triangulate(scene, camera), scene.sky_color)
    normal = np.empty(rt.normal_code.shape, np.float32)
    albedo = np.empty(rt.albedo_code.shape, np.float32)
    _decode(rt.normal_code, _SIGNED_LUT, normal)
    _decode(rt.albedo_code, _UNORM_LUT, albedo)
    return GBuffer(camera.width, camera.height, rt.depth_d24, normal, albedo, rt.material,
                   rt.depth_d24 == D24_MAX, camera)
