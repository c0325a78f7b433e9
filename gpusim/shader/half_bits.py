"""numpy's float32-to-float16 conversion on the bits, for numba kernels: the compiled shaders'
fp16 registers (``compiler.scalar_ops.to_half``) and the fp16 storage round trip
(``storage_round_trip``) both round through it, so they round as numpy does."""
from __future__ import annotations

import numpy as np
from gpusim.shader.jit import njit


@njit(cache=True, error_model="numpy")
def half_bits(f):
    """numpy's float32-to-float16 bits (``npy_floatbits_to_halfbits``, ties to even) of the
    float32 bits ``f``."""
    sign = np.uint32((f >> np.uint32(16)) & np.uint32(0x8000))
    f_exp = f & np.uint32(0x7F800000)
    if f_exp >= np.uint32(0x47800000):
        if f_exp == np.uint32(0x7F800000):
            f_sig = f & np.uint32(0x007FFFFF)
            if f_sig != np.uint32(0):
                ret = np.uint32(0x7C00) + (f_sig >> np.uint32(13))
                if ret == np.uint32(0x7C00):
                    ret += np.uint32(1)
                return sign + ret
            return sign + np.uint32(0x7C00)
        return sign + np.uint32(0x7C00)
    if f_exp <= np.uint32(0x38000000):
        if f_exp < np.uint32(0x33000000):
            return sign
        e = f_exp >> np.uint32(23)
        f_sig = np.uint32(0x00800000) + (f & np.uint32(0x007FFFFF))
        f_sig = f_sig >> (np.uint32(113) - e)
        if ((f_sig & np.uint32(0x00003FFF)) != np.uint32(0x00001000)) or (f & np.uint32(0x000007FF)) != np.uint32(0):
            f_sig += np.uint32(0x00001000)
        return sign + (f_sig >> np.uint32(13))
    h_exp = (f_exp - np.uint32(0x38000000)) >> np.uint32(13)
    f_sig = f & np.uint32(0x007FFFFF)
    if (f_sig & np.uint32(0x00003FFF)) != np.uint32(0x00001000):
        f_sig += np.uint32(0x00001000)
    return sign + h_exp + (f_sig >> np.uint32(13))
