"""Kernels compiled on their first call (``gpusim.shader.jit``): none before, the same values
as numba's own ``njit`` after, callees bound by name, by module attribute and by closure, and no
look-up but the dispatcher's own attributes compiles one."""
from __future__ import annotations

import sys
import types

import numpy as np

from gpusim.shader import jit


def _module() -> types.ModuleType:
    """Kernels defined in a fresh module, as a kernel module defines them."""
    mod = types.ModuleType("gpusim_test_jit_kernels")
    exec(compile('''
from gpusim.shader.jit import njit, prange
import numpy as np

@njit
def twice(x):
    return 2.0 * x

@njit
def by_name(a):
    out = np.empty_like(a)
    for i in prange(a.shape[0]):
        out[i] = twice(a[i]) + 1.0
    return out

def make(k):
    @njit
    def scaled(a):
        return twice(a[0]) * k
    return scaled
''', "<test_jit>", "exec"), mod.__dict__)
    sys.modules[mod.__name__] = mod
    return mod


def test_nothing_compiles_before_the_first_call():
    mod = _module()
    twice = mod.twice
    assert isinstance(twice, jit.Kernel) and twice._dispatcher is None
    assert getattr(mod.by_name, "cache_clear", None) is None  # (the technique's forget looks)
    assert mod.by_name._dispatcher is None and mod.twice.py_func(3.0) == 6.0
    a = np.arange(5, dtype=np.float64)
    assert np.array_equal(mod.by_name(a), 2.0 * a + 1.0)
    assert mod.by_name._dispatcher is not None
    assert mod.twice is twice.dispatcher()  # the module now binds the dispatcher
    assert mod.by_name.signatures


KERNELS = None  # a kernel module read by attribute (``test_callees_by_module_attribute``)


@jit.njit
def _through_module(x):
    return KERNELS.twice(x)


def test_callees_by_module_attribute_and_in_a_closure():
    global KERNELS
    KERNELS = _module()
    assert _through_module(4.0) == 8.0
    assert not isinstance(KERNELS.twice, jit.Kernel)
    assert _module().make(3.0)(np.array([2.0])) == 12.0
