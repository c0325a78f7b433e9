"""The ALU ops of ``gpusim.shader.alu`` on one pixel's float32 scalars, for compiled kernels.

Each function gives the bits the interpreter's numpy op gives on the same value: NaN in and out
as numpy's ``minimum`` / ``maximum`` propagate it and ``fmax`` drops it, a tie going to the
second operand as numpy's vector loops give it (so ``min(+0, -0)`` is -0), the saturations of
``rcp`` and ``rsq``, log2 and exp2 in float64 rounded to float32 (``alu._at_fp64``), and the
float16 rounding of an fp16 register (``alu.to_half``: numpy's round to nearest even, overflow
to infinity, subnormals kept). Compiled with numpy's error model: a division by zero gives
infinity, as the array op does, never an exception.
"""
from __future__ import annotations

import numpy as np
from gpusim.shader.jit import njit

from gpusim.shader.half_bits import half_bits

FLT_MAX = np.float32(np.finfo(np.float32).max)
ZERO = np.float32(0.0)
ONE = np.float32(1.0)
TINY = np.float32(1e-38)
EXP_MAX = np.float32(127.0)


@njit(cache=True, error_model="numpy")
def f_min(a, b):
    """``np.minimum``: NaN wins, a tie gives ``b``."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


@njit(cache=True, error_model="numpy")
def f_max(a, b):
    """``np.maximum``: NaN wins, a tie gives ``b``."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@njit(cache=True, error_model="numpy")
def f_sat(x):
    """``fmin(fmax(x, 0), 1)``: NaN becomes 0."""
    if x != x:
        return ZERO
    y = x if x > ZERO else ZERO
    return y if y < ONE else ONE


@njit(cache=True, error_model="numpy")
def f_finite(x):
    """NaN becomes 0, the rest clipped to +-FLT_MAX (``alu._finite``)."""
    if x != x:
        return ZERO
    if x > FLT_MAX:
        return FLT_MAX
    if x < -FLT_MAX:
        return -FLT_MAX
    return x


@njit(cache=True, error_model="numpy")
def f_rcp(a):
    return f_finite(ONE / a)


@njit(cache=True, error_model="numpy")
def f_rsq(a):
    return ONE / np.sqrt(f_max(abs(a), TINY))


@njit(cache=True, error_model="numpy")
def f_log(a):
    return np.float32(np.log2(np.float64(f_max(abs(a), TINY))))


@njit(cache=True, error_model="numpy")
def f_exp(a):
    return np.float32(np.exp2(np.float64(f_min(a, EXP_MAX))))


@njit(cache=True, error_model="numpy")
def f_frc(a):
    return a - np.floor(a)


@njit(cache=True, error_model="numpy")
def f_mova(a):
    """``rint(nan_to_num(a))``: NaN 0, infinities +-FLT_MAX, then to the nearest even integer."""
    return np.rint(f_finite(a))


@njit(cache=True, error_model="numpy")
def a0_index(v, offset, registers):
    """The constant register an a0-relative read takes (``EvalBackend.const_read``): the a0
    value in float64, NaN 0, plus the read's offset, to the nearest even integer, clamped into
    the array's ``registers``."""
    x = np.float64(v)
    if x != x:
        x = 0.0
    elif x == np.inf:
        x = 1.7976931348623157e308
    elif x == -np.inf:
        x = -1.7976931348623157e308
    x = np.rint(x + offset)
    if x < 0.0:
        return 0
    if x > registers - 1:
        return registers - 1
    return np.int64(x)


@njit(cache=True, error_model="numpy")
def clamp_register(k, registers):
    """A static or aL-relative index clamped into the array (``backend.clamp_index``)."""
    if k < 0:
        return 0
    if k > registers - 1:
        return registers - 1
    return k


@njit(cache=True, error_model="numpy")
def to_half(x, scratch, bits):
    """``x`` rounded to float16 and held as float32 (``alu.to_half``). ``scratch`` is a
    1-element float32 array and ``bits`` its uint32 view: a scalar's bits are read through them."""
    if x != x:
        return x
    scratch[0] = x
    h = half_bits(bits[0])
    e = (h >> np.uint32(10)) & np.uint32(0x1F)
    m = h & np.uint32(0x3FF)
    if e == np.uint32(0x1F):
        mag = np.inf
    elif e == np.uint32(0):
        mag = np.float64(m) * 5.960464477539063e-08  # 2**-24
    else:
        mag = (1024.0 + np.float64(m)) * 2.0 ** (np.int64(e) - 25)
    return np.float32(-mag if h & np.uint32(0x8000) else mag)
