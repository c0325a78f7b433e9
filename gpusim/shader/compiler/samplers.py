"""The fetch of each sampler state, compiled once for every kernel: ``sample.fetch_texel`` with
its filter and addressing fixed (``fetch_<filter>_<address>[_signed]``), so that numba folds
them away inside, while a compiled shader's kernel calls these rather than inlining
``fetch_texel`` at every fetch (a kernel of many fetches would take tens of seconds to compile).
Only scalars and the texels pass in and out: a call costs no reference counting.
``row_fetch_...``: the same fetch over one row of pixels, ``fetch_texel`` inlined in its loop
(a fetch outside any shader loop is made a row at a time: ``chunks``)."""
from __future__ import annotations

from gpusim.shader.jit import njit

from gpusim.shader.sample import fetch_texel


@njit(cache=True, error_model='numpy')
def fetch_point_clamp(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, False, False, False,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_point_clamp_signed(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, False, False, True,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_point_wrap(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, False, True, False,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_point_wrap_signed(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, False, True, True,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_point_border(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, False, False, False,
                       True, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_point_border_signed(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, False, False, True,
                       True, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_bilinear_clamp(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, True, False, False,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_bilinear_clamp_signed(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, True, False, True,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_bilinear_wrap(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, True, True, False,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_bilinear_wrap_signed(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, True, True, True,
                       False, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_bilinear_border(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, True, False, False,
                       True, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def fetch_bilinear_border_signed(uu, vv, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3):
    return fetch_texel(uu, vv, su, sv, ou, ov, bw, bh, texels, True, False, True,
                       True, b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_point_clamp(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, False, False, False, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_point_clamp_signed(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, False, False, True, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_point_wrap(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, False, True, False, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_point_wrap_signed(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, False, True, True, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_point_border(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, False, False, False, True,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_point_border_signed(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, False, False, True, True,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_bilinear_clamp(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, True, False, False, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_bilinear_clamp_signed(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, True, False, True, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_bilinear_wrap(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, True, True, False, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_bilinear_wrap_signed(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, True, True, True, False,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_bilinear_border(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, True, False, False, True,
            b0, b1, b2, b3)


@njit(cache=True, error_model='numpy')
def row_fetch_bilinear_border_signed(U, V, su, sv, ou, ov, bw, bh, texels, b0, b1, b2, b3, cu, cv, t0, t1, t2, t3):
    for x in range(U.shape[0]):
        cu[x], cv[x], t0[x], t1[x], t2[x], t3[x] = fetch_texel(
            U[x], V[x], su, sv, ou, ov, bw, bh, texels, True, False, True, True,
            b0, b1, b2, b3)


def sampler_name(bilinear: bool, address: str, signed: bool) -> str:
    """The function of this module that fetches with that state."""
    return f"fetch_{'bilinear' if bilinear else 'point'}_{address}{'_signed' if signed else ''}"
