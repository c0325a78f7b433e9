"""Texture sampling as the texture units do it: texel-centred addressing, clamp, wrap or border,
point or bilinear (mip levels and trilinear: ``gpusim.shader.mips``).

Bilinear weights are quantised to ``BILINEAR_WEIGHT_BITS`` fractional bits before filtering, as
fixed-function filters do (the exact Xenos and RSX sub-texel precision is not public: 8 bits is a
model choice, tested for its effect on the blur in tests/techniques/ssao_blur/test_blur_kernels.py). NVIDIA documents
8 bits of fraction for the filter of its later GPUs (the CUDA programming guide's texture
fetching appendix, as quoted at forums.developer.nvidia.com/t/tex1d-accuracy/6801); Xenos's
``getWeights`` returns the fractions its filter uses, at a precision not public (Xenia computes
them at host float precision, frac(t * size - 0.5): xenia-project/xenia
src/xenia/gpu/dxbc_shader_translator_fetch.cc), taken as the same 8 bits, so that the PCF of
``pcf`` is one kernel on both GPUs.
"""
from __future__ import annotations

import math

import numpy as np
from gpusim.shader.jit import njit

BILINEAR_WEIGHT_BITS = 8


def _axis(coord: np.ndarray, size: int, filt: str, wrap: bool):
    fix = (lambda i: np.mod(i, size)) if wrap else (lambda i: np.clip(i, 0, size - 1))
    if filt == "point":
        return fix(np.floor(coord).astype(np.int64)), None, None
    s = coord - 0.5
    i0 = np.floor(s)
    scale = float(1 << BILINEAR_WEIGHT_BITS)
    f = (np.rint((s - i0) * scale) / scale).astype(np.float32)
    i0 = i0.astype(np.int64)
    return fix(i0), fix(i0 + 1), f


def texel_coords(u, v, width: int, height: int, wrap: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Texel-space coordinates as the address unit sees them, float64 and finite: NaN becomes
    coordinate 0 (the edge of the texture), clamped addressing clips one texel past each edge
    (every coordinate beyond reads the edge texel, and huge ones then convert to integers),
    wrapped addressing repeats."""
    u = np.nan_to_num(np.asarray(u, dtype=np.float64), nan=0.0, posinf=width, neginf=0.0)
    v = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0, posinf=height, neginf=0.0)
    if wrap:
        return np.mod(u, width), np.mod(v, height)
    return np.clip(u, -1.0, width + 1.0), np.clip(v, -1.0, height + 1.0)


def sample(texels: np.ndarray, u: np.ndarray, v: np.ndarray, filt: str, wrap: bool = False) -> np.ndarray:
    """Sample ``texels`` (H, W, C float32) at texel-space coordinates ``u``, ``v`` (any shape).

    Returns ``u.shape + (C,)`` float32. Addressing is clamp-to-edge, or wrap (repeat).
    """
    h, w = texels.shape[:2]
    u, v = texel_coords(u, v, w, h, wrap)
    iu0, iu1, fu = _axis(u, w, filt, wrap)
    iv0, iv1, fv = _axis(v, h, filt, wrap)
    if filt == "point":
        return texels[iv0, iu0]
    fu = fu[..., None]
    fv = fv[..., None]
    top = texels[iv0, iu0] * (1 - fu) + texels[iv0, iu1] * fu
    bot = texels[iv1, iu0] * (1 - fu) + texels[iv1, iu1] * fu
    return (top * (1 - fv) + bot * fv).astype(np.float32)


def sample_border(texels: np.ndarray, u: np.ndarray, v: np.ndarray, filt: str,
                  border: np.ndarray) -> np.ndarray:
    """``sample`` with clamp-to-border addressing: each tap outside the texture reads ``border``
    (C float32) instead of a texel; the coordinates are clipped as clamped ones are
    (``texel_coords``), so one a texel or more outside reads the border alone."""
    h, w = texels.shape[:2]
    u, v = texel_coords(u, v, w, h)
    bc = np.asarray(border, np.float32)[: texels.shape[2]]

    def tap(iv, iu):
        inside = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
        t = texels[np.clip(iv, 0, h - 1), np.clip(iu, 0, w - 1)]
        return np.where(inside[..., None], t, bc)

    if filt == "point":
        return tap(np.floor(v).astype(np.int64), np.floor(u).astype(np.int64)).astype(np.float32)
    scale = float(1 << BILINEAR_WEIGHT_BITS)
    su, sv = u - 0.5, v - 0.5
    iu0, iv0 = np.floor(su), np.floor(sv)
    fu = (np.rint((su - iu0) * scale) / scale).astype(np.float32)[..., None]
    fv = (np.rint((sv - iv0) * scale) / scale).astype(np.float32)[..., None]
    iu0, iv0 = iu0.astype(np.int64), iv0.astype(np.int64)
    top = tap(iv0, iu0) * (1 - fu) + tap(iv0, iu0 + 1) * fu
    bot = tap(iv0 + 1, iu0) * (1 - fu) + tap(iv0 + 1, iu0 + 1) * fu
    return (top * (1 - fv) + bot * fv).astype(np.float32)


@njit(cache=True)
def _npy_mod(a, n):
    """``np.mod`` of float64 ``a`` by a positive float64 ``n``, as numpy computes it (fmod, then
    moved into the divisor's sign; a tiny negative ``a`` can give exactly ``n``)."""
    if 0.0 < a < n:
        return a
    m = np.fmod(a, n)
    if m != 0.0:
        if m < 0.0:
            m += n
    else:
        m = 0.0
    return m


@njit(cache=True)
def _address(c, size, wrap):
    """``texel_coords`` of one float64 coordinate: NaN -> 0, +inf -> ``size``, -inf -> 0,
    then wrapped or clipped to one texel past each edge."""
    if c != c:
        c = 0.0
    elif c == math.inf:
        c = size
    elif c == -math.inf:
        c = 0.0
    if wrap:
        return _npy_mod(c, size)
    if c < -1.0:
        return -1.0
    if c > size + 1.0:
        return size + 1.0
    return c


@njit(cache=True)
def _fix(i, size, wrap):
    """A texel index wrapped (non-negative modulo) or clamped into [0, size)."""
    if wrap:
        r = i % size
        if r < 0:
            r += size
        return r
    if i < 0:
        return 0
    if i > size - 1:
        return size - 1
    return i


@njit(cache=True, inline="always")
def _texel(texels, iv, iu, c, border, bc):
    """Texel (iv, iu) channel ``c`` (the last channel for a ``c`` past it: its value then goes
    unused); with ``border`` an index outside the texture reads the border colour ``bc``
    (indices then come unclamped)."""
    h, w, nc = texels.shape
    if border:
        if iu < 0 or iv < 0 or iu >= w or iv >= h:
            return bc
    return texels[iv, iu, c if c < nc else nc - 1]


@njit(cache=True, inline="always")
def _point(texels, iv, iu, c, border, bc, signed):
    t = _texel(texels, iv, iu, c, border, bc)
    return t * np.float32(2.0) - np.float32(1.0) if signed else t


@njit(cache=True, inline="always")
def _bilinear(texels, iv0, iv1, iu0, iu1, fu, fv, gu, gv, c, border, bc, signed):
    top = _texel(texels, iv0, iu0, c, border, bc) * gu + _texel(texels, iv0, iu1, c, border, bc) * fu
    bot = _texel(texels, iv1, iu0, c, border, bc) * gu + _texel(texels, iv1, iu1, c, border, bc) * fu
    t = top * gv + bot * fv
    return t * np.float32(2.0) - np.float32(1.0) if signed else t


@njit(cache=True, inline="always")
def fetch_texel(uu, vv, scale_u, scale_v, off_u, off_v, bind_w, bind_h, texels, bilinear, wrap,
                signed, border, b0, b1, b2, b3):
    """One fetch at one pixel whose coordinate is ``uu``, ``vv`` (float32, [0, 1] units):
    returns the float32 texel-space (u, v) the address unit sees and the texel's four channels
    (channels past the texture's repeat its last: unused). Every fetch kernel calls it (the
    per-fetch loops below and a compiled shader's samplers), so they all compute the same bits.
    ``border``: clamped addressing whose taps outside the texture read ``b0`` .. ``b3``. Only
    scalars and the texels pass in and out: a call costs no reference counting."""
    h, w, nc = texels.shape
    scale = float(1 << BILINEAR_WEIGHT_BITS)
    inv_scale = 1.0 / scale  # a power of two: multiplying by it is dividing, exactly
    one = np.float32(1.0)
    fw, fh = float(w), float(h)
    u = _address(np.float64(uu) * scale_u + off_u, float(bind_w), wrap)
    v = _address(np.float64(vv) * scale_v + off_v, float(bind_h), wrap)
    cu = np.float32(u)
    cv = np.float32(v)
    if not (bind_w == w and bind_h == h):
        u = _address(u, fw, wrap)
        v = _address(v, fh, wrap)
    elif wrap:  # addressing again is the identity on [0, size), and size wraps to 0
        u = 0.0 if u == fw else u
        v = 0.0 if v == fh else v
    if not bilinear:
        iu = np.int64(np.floor(u))
        iv = np.int64(np.floor(v))
        if not border:
            iu = _fix(iu, w, wrap)
            iv = _fix(iv, h, wrap)
        return (cu, cv, _point(texels, iv, iu, 0, border, b0, signed),
                _point(texels, iv, iu, 1, border, b1, signed),
                _point(texels, iv, iu, 2, border, b2, signed),
                _point(texels, iv, iu, 3, border, b3, signed))
    su = u - 0.5
    sv = v - 0.5
    fu0 = np.floor(su)
    fv0 = np.floor(sv)
    fu = np.float32(np.rint((su - fu0) * scale) * inv_scale)
    fv = np.float32(np.rint((sv - fv0) * scale) * inv_scale)
    iu0 = np.int64(fu0)
    iv0 = np.int64(fv0)
    iu1 = iu0 + 1
    iv1 = iv0 + 1
    if not border:
        iu1 = _fix(iu1, w, wrap)
        iv1 = _fix(iv1, h, wrap)
        iu0 = _fix(iu0, w, wrap)
        iv0 = _fix(iv0, h, wrap)
    gu = one - fu
    gv = one - fv
    return (cu, cv, _bilinear(texels, iv0, iv1, iu0, iu1, fu, fv, gu, gv, 0, border, b0, signed),
            _bilinear(texels, iv0, iv1, iu0, iu1, fu, fv, gu, gv, 1, border, b1, signed),
            _bilinear(texels, iv0, iv1, iu0, iu1, fu, fv, gu, gv, 2, border, b2, signed),
            _bilinear(texels, iv0, iv1, iu0, iu1, fu, fv, gu, gv, 3, border, b3, signed))


@njit(cache=True)
def _fetch_kernel(uv, scale_u, scale_v, off_u, off_v, bind_w, bind_h, texels, bilinear, wrap,
                  signed, border, bc, cu, cv, out):
    """Every pixel of one fetch: the coordinate arithmetic of ``EvalBackend.tfetch`` (float64),
    the float32 coordinates it records, then ``sample`` (which re-applies ``texel_coords``) with
    float32 filtering; ``signed`` maps the result to [-1, 1] in float32. One thread: a pixel loop
    split over numba's threads (``prange``) took 20 s to compile for each layout of its arrays,
    and waited milliseconds for its second thread on a busy core."""
    nc = out.shape[1]
    for p in range(uv.shape[0]):
        cu[p], cv[p], t0, t1, t2, t3 = fetch_texel(
            uv[p, 0], uv[p, 1], scale_u, scale_v, off_u, off_v, bind_w, bind_h, texels, bilinear,
            wrap, signed, border, bc[0], bc[min(1, nc - 1)], bc[min(2, nc - 1)], bc[min(3, nc - 1)])
        out[p, 0] = t0
        if nc > 1:
            out[p, 1] = t1
        if nc > 2:
            out[p, 2] = t2
        if nc > 3:
            out[p, 3] = t3


def fetch(texels: np.ndarray, uv: np.ndarray, size: tuple[int, int], offset, filt: str,
          wrap: bool = False, signed: bool = False, border=None):
    """One texture fetch over every pixel: ``uv`` (..., >= 2 float32, the [0, 1] coordinates)
    scaled by the bound ``size`` (width, height) and moved by ``offset`` texels.

    Returns (u, v, texels): the float32 texel-space coordinates the address unit sees
    (``texel_coords``) and the ``sample`` of ``texels`` there (``u.shape + (C,)`` float32,
    mapped to [-1, 1] when ``signed``), bit for bit what those two numpy functions give, in one
    pass without their float64 temporaries. ``border`` (C float32 values, clamped addressing):
    a tap outside the texture reads it (``sample_border``)."""
    lead = uv.shape[:-1]
    flat = uv.reshape(-1, uv.shape[-1])
    n = flat.shape[0]
    nc = texels.shape[2]
    cu = np.empty(n, np.float32)
    cv = np.empty(n, np.float32)
    out = np.empty((n, nc), np.float32)
    bc = np.zeros(nc, np.float32) if border is None else np.asarray(border, np.float32)[:nc]
    _fetch_kernel(flat, float(size[0]), float(size[1]), float(offset[0]), float(offset[1]),
           int(size[0]), int(size[1]), texels, filt == "bilinear", bool(wrap) and border is None,
           bool(signed), border is not None, np.ascontiguousarray(bc), cu, cv, out)
    return cu.reshape(lead), cv.reshape(lead), out.reshape(lead + (nc,))


def pcf(depth: np.ndarray, u: np.ndarray, v: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """The 2x2 bilinear percentage-closer filter of a depth texture at texel-space ``u``, ``v``
    (texel centres at i + 0.5, clamp-to-edge) for receivers at depth ``ref``: each of the four
    texels a bilinear fetch reads is lit (1) where ``min(ref, 1) <= stored`` (LESS_EQUAL: the
    receiver is not behind the occluder) and the four are mixed with the bilinear weights at
    ``BILINEAR_WEIGHT_BITS`` of sub-texel fraction.

    ``depth`` (H, W) float32 holds the stored D24 depth as a fetch reads it (code / (2^24 - 1)
    in float32); the compare is of float32 values, the reference clamped to 1 first as a D24
    texture's compare does (RPCS3 rpcs3/Emu/RSX/Program/GLSLSnippets/RSXProg/
    RSXFragmentTextureOps.glsl ``_texcoord_xform_shadow``: "Clamp to MAX_DEPTH to simulate UINT
    buffer behavior"). A NaN reference is unlit. With lit values of 0 or 1 and weights that are
    multiples of 2^-8 every sum and product is exact in float32, so the order of the mix does not
    change a bit. Returns ``u.shape + (1,)`` float32."""
    h, w = depth.shape
    u, v = texel_coords(u, v, w, h)
    iu0, iu1, fu = _axis(u, w, "bilinear", False)
    iv0, iv1, fv = _axis(v, h, "bilinear", False)
    r = np.minimum(np.asarray(ref, np.float32), np.float32(1.0))

    def lit(iv, iu):
        return (r <= depth[iv, iu]).astype(np.float32)

    l00, l10, l01, l11 = lit(iv0, iu0), lit(iv0, iu1), lit(iv1, iu0), lit(iv1, iu1)
    top = (l10 - l00) * fu + l00
    bot = (l11 - l01) * fu + l01
    return ((bot - top) * fv + top).astype(np.float32)[..., None]


@njit(cache=True, error_model="numpy")
def _pcf_axis(c, size):
    """``_axis`` of one clamped bilinear coordinate: the two texel indices and the weight of
    the second at ``BILINEAR_WEIGHT_BITS`` of fraction."""
    scale = float(1 << BILINEAR_WEIGHT_BITS)
    s = c - 0.5
    f0 = np.floor(s)
    f = np.float32(np.rint((s - f0) * scale) / scale)
    i0 = np.int64(f0)
    return _fix(i0, size, False), _fix(i0 + 1, size, False), f


@njit(cache=True, error_model="numpy")
def pcf_texel(uu, vv, ref, scale_u, scale_v, off_u, off_v, bind_w, bind_h, depth):
    """``pcf`` at one pixel, with the coordinate arithmetic of ``EvalBackend._compare_fetch``:
    ``uu``, ``vv`` in [0, 1] units scaled by the bound size and moved by the offset (float64),
    ``ref`` the receiver's depth; ``depth`` (H, W, 1) float32. Returns the float32 texel-space
    (u, v) recorded and the filtered value."""
    h, w = depth.shape[0], depth.shape[1]
    u = _address(np.float64(uu) * scale_u + off_u, float(bind_w), False)
    v = _address(np.float64(vv) * scale_v + off_v, float(bind_h), False)
    cu = np.float32(u)
    cv = np.float32(v)
    u = _address(u, float(w), False)
    v = _address(v, float(h), False)
    iu0, iu1, fu = _pcf_axis(u, w)
    iv0, iv1, fv = _pcf_axis(v, h)
    one = np.float32(1.0)
    r = ref if ref != ref or ref < one else one
    l00 = np.float32(1.0) if r <= depth[iv0, iu0, 0] else np.float32(0.0)
    l10 = np.float32(1.0) if r <= depth[iv0, iu1, 0] else np.float32(0.0)
    l01 = np.float32(1.0) if r <= depth[iv1, iu0, 0] else np.float32(0.0)
    l11 = np.float32(1.0) if r <= depth[iv1, iu1, 0] else np.float32(0.0)
    top = (l10 - l00) * fu + l00
    bot = (l11 - l01) * fu + l01
    return cu, cv, (bot - top) * fv + top
