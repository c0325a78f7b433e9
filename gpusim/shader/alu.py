"""The ALU ops as the eval backend computes them, on float32 arrays of shape (..., comps): the
opcode table ``ALU_EVAL`` with the machines' saturation (rcp of 0 gives +-FLT_MAX, NaN clamps
to 0), fp16 register rounding (``to_half``), and the helpers that compute a value uniform over
the pixels once per component rather than once per pixel. add, mul, mad and the dot products
run through ``evalops``'s one-pass kernels where they apply.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from gpusim.shader import evalops, ir


def register_dtype(registers: int) -> np.dtype:
    """The smallest signed integer type holding the indices of ``registers`` constant registers
    (and -1, the consumers' padding): the a0 index arrays, one per pixel, read and loop trip."""
    for t in (np.int8, np.int16, np.int32):
        if registers - 1 <= np.iinfo(t).max:
            return np.dtype(t)
    return np.dtype(np.int64)


def _is_uniform(a: np.ndarray) -> bool:
    """Whether ``a`` (..., c) holds one value per component, broadcast over every pixel."""
    return a.ndim >= 2 and not any(a.strides[:-1])


def uniform_lead(arrays) -> tuple | None:
    """The common leading (pixel) shape of ``arrays`` when every one is uniform, else None
    (decided at the first operand with a pixel stride, the common case, without more tests)."""
    lead = arrays[0].shape[:-1]
    for x in arrays:
        if x.ndim < 2 or any(x.strides[:-1]) or x.shape[:-1] != lead:
            return None
    return lead


def uniform_map(f, a: np.ndarray) -> np.ndarray:
    """Elementwise ``f`` of ``a``, computed once per component when ``a`` is uniform."""
    if _is_uniform(a):
        return np.broadcast_to(f(a[(slice(0, 1),) * (a.ndim - 1)]), a.shape)
    return f(a)


def pick(a: np.ndarray, idx: list[int]) -> np.ndarray:
    """Components ``idx`` of ``a`` (..., c): a view when they are consecutive or ``a`` is
    uniform, the copy of fancy indexing otherwise; the same values either way."""
    k = len(idx)
    if idx == list(range(idx[0], idx[0] + k)):
        return a[..., idx[0]:idx[0] + k]
    if idx.count(idx[0]) == k:  # a replicated component (p.xxxx): a stride-0 view of it
        return np.broadcast_to(a[..., idx[0]:idx[0] + 1], a.shape[:-1] + (k,))
    if _is_uniform(a):
        return np.broadcast_to(a[(0,) * (a.ndim - 1)][idx], a.shape[:-1] + (k,))
    return a[..., idx]


_FLT_MAX = np.finfo(np.float32).max


def _finite(x):
    """Saturate to +-FLT_MAX as the ALUs do (rcp of +-0 or of a denormal gives +-max, not inf);
    NaN becomes 0."""
    return np.where(np.isnan(x), np.float32(0.0), np.clip(x, -_FLT_MAX, _FLT_MAX))


def _saturate(x):
    """Clamp to [0, 1]; NaN becomes 0 (``fmax`` returns the number where one side is NaN)."""
    return np.fmin(np.fmax(x, np.float32(0.0)), np.float32(1.0))


def to_half(x: np.ndarray) -> np.ndarray:
    """``x`` rounded to float16 (round to nearest even; beyond 65504 infinite, as fp16 is) and
    held as float32: the value an fp16 register stores."""
    with np.errstate(all="ignore"):
        return np.asarray(x, np.float32).astype(np.float16).astype(np.float32)


def _at_fp64(f, a):
    """``f`` of float32 ``a`` computed in float64 and rounded to float32: a log2 or exp2 whose
    bits do not depend on the CPU (numpy's float32 ones take the machine's SIMD paths, which
    differ from libm's in the last bit) and equal a compiled kernel's (``gpusim.shader.compiler``)."""
    return f(a.astype(np.float64)).astype(np.float32)


def _rsq(a):
    return 1.0 / np.sqrt(np.maximum(np.abs(a), np.float32(1e-38)))


def _nrm(a):
    """``a.xyz * rsq(dp3(a, a))``: the rsq saturates at zero length, so a zero vector stays 0."""
    xyz = a[..., :3]
    return xyz * _rsq(_dp(xyz, xyz, 3))[..., None]


def _div(a, b):
    """``a * rcp(b)``: the reciprocal saturating as ``rcp`` does."""
    return _binary(np.multiply)(a, _finite(np.divide(np.float32(1.0), b)))


def _dot(a, b):
    """Sum of the component products, added in component order, without a strided reduction
    over the last axis."""
    out = np.multiply(a[..., 0], b[..., 0])
    term = np.empty_like(out)
    for k in range(1, a.shape[-1]):
        np.add(out, np.multiply(a[..., k], b[..., k], out=term), out=out)
    return out


def _dp(a, b, comps: int):
    """dp3/dp4: the one-pass kernel, or ``_dot`` of numpy's broadcasting where it does not apply."""
    out = evalops.dot(a, b, comps)
    if out is not None:
        return out
    return _dot(*_bcast(a[..., :comps], b[..., :comps]))


def _bcast(*a):
    n = max(x.shape[-1] for x in a)
    return [x if x.shape[-1] == n else np.broadcast_to(x[..., :1], x.shape[:-1] + (n,)) for x in a]


def _binary(f):
    return lambda a, b: f(*_bcast(a, b))


def _arith(op: int):
    """add, mul or mad: the one-pass kernel, or numpy's broadcasting where it does not apply."""
    def run(*srcs):
        out = evalops.arith(op, *srcs)
        if out is not None:
            return out
        x = _bcast(*srcs)
        return x[0] + x[1] if op == evalops.ADD else x[0] * x[1] if op == evalops.MUL else x[0] * x[1] + x[2]
    return run


def _nrm2(a):
    """``a.xy * rsq(dp2(a, a))``: the two-lane normalize, zero staying zero as ``_nrm``'s."""
    xy = a[..., :2]
    return xy * _rsq(_dp(xy, xy, 2))[..., None]


def _set(compare):
    """A compare op: 1.0 where ``compare`` holds, else 0.0 (numpy's: a NaN compares false,
    and unequal)."""
    return lambda a, b: compare(*_bcast(a, b)).astype(np.float32)


def _cnd(c, a, b):
    """The select: ``a`` where ``c`` != 0 (NaN included), else ``b``."""
    x, y, z = _bcast(c, a, b)
    return np.where(x != 0, y, z)


ARITH = {"add": evalops.ADD, "mul": evalops.MUL, "mad": evalops.MAD}
ONE_COMP = frozenset(ir.REDUCING) | {"mova"}

ALU_EVAL: dict[str, Callable] = {
    "add": _arith(evalops.ADD),
    "mul": _arith(evalops.MUL),
    "mad": _arith(evalops.MAD),
    "dp3": lambda a, b: _dp(a, b, 3),
    "dp4": lambda a, b: _dp(a, b, 4),
    "min": _binary(np.minimum),
    "max": _binary(np.maximum),
    "cmp": lambda a, b, c: (lambda x, y, z: np.where(x >= 0, y, z))(*_bcast(a, b, c)),
    "frc": lambda a: a - np.floor(a),
    "rcp": lambda a: _finite(np.divide(np.float32(1.0), a)),
    "rsq": _rsq,
    "log": lambda a: _at_fp64(np.log2, np.maximum(np.abs(a), np.float32(1e-38))),
    "exp": lambda a: _at_fp64(np.exp2, np.minimum(a, np.float32(127.0))),
    "mov": lambda a: a,
    "sat": _saturate,
    "abs": np.abs,
    "nrm": _nrm,
    "div": _div,
    "half": to_half,
    "mova": lambda a: np.rint(np.nan_to_num(a)),
    "slt": _set(np.less),
    "sle": _set(np.less_equal),
    "sgt": _set(np.greater),
    "sge": _set(np.greater_equal),
    "seq": _set(np.equal),
    "sne": _set(np.not_equal),
    "cnd": _cnd,
    "dp2": lambda a, b: _dp(a, b, 2),
    "nrm2": _nrm2,
}
