"""Fast float32 arithmetic of the eval backend: add, mul and mad over (..., n) operands whose
last axis is n or 1 (a scalar broadcast over the components, as the ALUs replicate it).

numpy broadcasts a one-component operand over four with a stride-0 innermost loop of length 4,
many times slower than a plain pass, and ``x * y + z`` allocates twice. These kernels make one
pass with one output. Each product and sum rounds to float32 separately, as numpy's do (no
``fastmath``: LLVM never contracts ``x * y + z`` into an FMA then), so results are bit for bit
numpy's on every non-NaN value (tests/shader/test_evalops.py).
"""
from __future__ import annotations

import numpy as np
from gpusim.shader.jit import njit

ADD, MUL, MAD = 0, 1, 2


@njit(cache=True)
def _arith_kernel(op, x, y, z, out):
    """out[i, k] = x*y (MUL), x+y (ADD) or x*y+z (MAD), each operand read at component k or 0
    (a one-component operand is replicated)."""
    n = out.shape[1]
    sx = 1 if x.shape[1] == n else 0
    sy = 1 if y.shape[1] == n else 0
    sz = 1 if z.shape[1] == n else 0
    for i in range(out.shape[0]):
        for k in range(n):
            a = x[i, k * sx]
            b = y[i, k * sy]
            if op == MUL:
                out[i, k] = a * b
            elif op == ADD:
                out[i, k] = a + b
            else:
                out[i, k] = a * b + z[i, k * sz]


def _flat(a: np.ndarray) -> np.ndarray:
    """(N, c) view of a (..., c) operand (a copy only when its strides do not allow a view)."""
    return a.reshape(-1, a.shape[-1])


def arith(op: int, *srcs: np.ndarray) -> np.ndarray | None:
    """``op`` over float32 ``srcs`` of one leading shape; None when they do not qualify (another
    dtype, other leading shapes), for the caller's numpy path."""
    lead = srcs[0].shape[:-1]
    n = max(s.shape[-1] for s in srcs)
    for s in srcs:
        if s.dtype != np.float32 or s.shape[:-1] != lead or s.shape[-1] not in (1, n) or not lead:
            return None
    out = np.empty(lead + (n,), np.float32)
    if n == 1:  # numpy's own loops are fast here (no short innermost axis): one output, in place
        if op == ADD:
            return np.add(srcs[0], srcs[1], out=out)
        np.multiply(srcs[0], srcs[1], out=out)
        return out if op == MUL else np.add(out, srcs[2], out=out)
    flat = [_flat(s) for s in srcs]
    z = flat[2] if op == MAD else flat[0]
    _arith_kernel(op, flat[0], flat[1], z, out.reshape(-1, n))
    return out


@njit(cache=True)
def _dot_kernel(x, y, out):
    """out[i] = x[i, 0]*y[i, 0] + x[i, 1]*y[i, 1] + ..., summed in component order, each operand
    read at component k or 0 (a one-component operand replicated), over out's n = x or y comps."""
    n = max(x.shape[1], y.shape[1])
    sx = 1 if x.shape[1] == n else 0
    sy = 1 if y.shape[1] == n else 0
    for i in range(out.shape[0]):
        acc = x[i, 0] * y[i, 0]
        for k in range(1, n):
            acc = acc + x[i, k * sx] * y[i, k * sy]
        out[i] = acc


def dot(a: np.ndarray, b: np.ndarray, comps: int) -> np.ndarray | None:
    """dp3 (``comps`` 3) or dp4 of float32 ``a`` and ``b`` (..., c) of one leading shape, the
    first ``comps`` components of each (a narrower operand's first replicated, as numpy's
    broadcasting of the reference gives): shape (...), the products added in component order
    in one pass. None when they do not qualify."""
    lead = a.shape[:-1]
    if a.dtype != np.float32 or b.dtype != np.float32 or b.shape[:-1] != lead or not lead:
        return None
    x, y = a[..., :comps], b[..., :comps]
    n = max(x.shape[-1], y.shape[-1])
    if x.shape[-1] not in (1, n) or y.shape[-1] not in (1, n):
        return None
    out = np.empty(lead, np.float32)
    _dot_kernel(_flat(x), _flat(y), out.reshape(-1))
    return out
