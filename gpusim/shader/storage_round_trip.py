"""A storage format's round trip (``Format.round_trip``: float32 values stored and read back) in
one pass over the values, bit for bit what the format's ``quantize`` then ``dequantize`` give.

numpy takes four to six passes and as many temporaries for it (NaN and infinities mapped, a
clamp, the conversion, the conversion back): the round trip of every target a draw writes was
8% of a reproduction. Each kernel here reads a value once and writes its stored value once.
"""
from __future__ import annotations

import numpy as np
from gpusim.shader.jit import njit

from gpusim.shader.half_bits import half_bits

_F32_MAX = np.float32(np.finfo(np.float32).max)
_D24_MAX = float((1 << 24) - 1)


@njit(cache=True, error_model="numpy")
def _unorm8(src, dst):
    """unorm8: NaN and below 0 to 0, above 1 (and +inf) to 1, to the nearest of 255 steps."""
    for k in range(src.size):
        v = src[k]
        if not v > np.float32(0.0):
            v = np.float32(0.0)
        elif v > np.float32(1.0):
            v = np.float32(1.0)
        dst[k] = np.float32(np.uint8(np.rint(v * np.float32(255.0)))) / np.float32(255.0)


@njit(cache=True, error_model="numpy")
def _unorm24(src, dst):
    """D24: clamped to [0, 1] in float64 (NaN 0), to the nearest of 2**24 - 1 steps, read back
    in float64 and rounded to float32."""
    for k in range(src.size):
        v = np.float64(src[k])
        if not v > 0.0:
            v = 0.0
        elif v > 1.0:
            v = 1.0
        dst[k] = np.float32(np.float64(np.uint32(np.rint(v * _D24_MAX))) / _D24_MAX)


@njit(cache=True, error_model="numpy")
def _float16(src, dst):
    """fp16: NaN 0, clamped to +-65504 (infinities too), to the nearest half (ties to even, as
    numpy's conversion: ``half_bits``), read back exactly; on the values' bits."""
    sb = src.view(np.uint32)
    db = dst.view(np.uint32)
    for k in range(sb.size):
        f = sb[k]
        mag = f & np.uint32(0x7FFFFFFF)
        if mag > np.uint32(0x7F800000):  # NaN
            f = np.uint32(0)
        elif mag > np.uint32(0x477FE000):  # past 65504, infinities too
            f = (f & np.uint32(0x80000000)) | np.uint32(0x477FE000)
        h = half_bits(f)
        sign = (h & np.uint32(0x8000)) << np.uint32(16)
        e = (h >> np.uint32(10)) & np.uint32(0x1F)
        m = h & np.uint32(0x3FF)
        if e != np.uint32(0):
            db[k] = sign | ((e + np.uint32(112)) << np.uint32(23)) | (m << np.uint32(13))
        else:  # zero or subnormal: m * 2**-24, exact in float32
            dst[k] = np.float32(m) * np.float32(5.960464477539063e-08)
            db[k] = db[k] | sign


@njit(cache=True, error_model="numpy")
def _float32(src, dst):
    """fp32: NaN 0, infinities to the largest finite float32 of their sign."""
    for k in range(src.size):
        v = src[k]
        if v != v:
            v = np.float32(0.0)
        elif v > _F32_MAX:
            v = _F32_MAX
        elif v < -_F32_MAX:
            v = -_F32_MAX
        dst[k] = v


KERNELS = {"unorm": _unorm8, "unorm24": _unorm24, "float16": _float16, "float32": _float32}


def round_trip(kind: str, values: np.ndarray) -> np.ndarray:
    """``values`` (float32) stored in a format of ``kind`` and read back, as a new float32 array
    of their shape."""
    src = np.ascontiguousarray(values, dtype=np.float32)
    out = np.empty(src.shape, np.float32)
    KERNELS[kind](src.reshape(-1), out.reshape(-1))
    return out
