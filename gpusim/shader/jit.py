"""numba's ``njit``, imported when a kernel is first called: a run that calls no kernel (a level
that traces the shaders and evaluates no pixel, ``roofline`` and ``analytic``) does not pay
numba's import (0.25-0.4 s of a 2 s roofline reproduction).

``njit(**options)`` returns a ``Kernel``: the Python function and the options, compiled (or
loaded from numba's cache, ``cache=True`` as before) by ``numba.njit`` on the first call. A
kernel's code calls other kernels by the names its module binds them to (or its closure
holds), which numba types as it compiles: before a kernel is compiled, every ``Kernel`` those
names hold becomes its numba dispatcher, in the module (or cell) itself, so whatever numba
compiles sees dispatchers only (``prange`` becomes numba's the same way; a module's kernel read
as ``mod.fn`` becomes its dispatcher in the module). A ``Kernel``'s ``py_func`` is the function
and its dispatcher's attributes (``signatures``, ``overloads``, ...) are the dispatcher's; no
other look-up compiles it. Code compiled by ``numba.njit`` itself cannot type a ``Kernel``: a
function of one's own that calls gpusim's kernels is decorated with this ``njit`` (or calls
``kernel.dispatcher()``).
"""
from __future__ import annotations

import types
from typing import Any, Callable


class _PRange:
    """``numba.prange`` in a kernel, bound as the kernel compiles (``range`` when called from
    Python)."""

    def __call__(self, *args):
        return range(*args)


prange = _PRange()

_DISPATCHER_ATTRIBUTES = frozenset({
    "signatures", "nopython_signatures", "overloads", "stats", "targetoptions", "compile",
    "recompile", "inspect_types", "inspect_llvm", "inspect_asm", "parallel_diagnostics",
    "get_metadata"})


class Kernel:
    """A function numba compiles on the first call (``njit``)."""

    def __init__(self, fn: Callable, options: dict[str, Any]):
        self.py_function = fn
        self.options = options
        self._dispatcher = None
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__module__ = fn.__module__
        self.__wrapped__ = fn

    def dispatcher(self):
        """The numba dispatcher, made on the first use (the kernels this one calls first)."""
        if self._dispatcher is None:
            import numba

            _bind_callees(self.py_function)
            self._dispatcher = numba.njit(**self.options)(self.py_function)
        return self._dispatcher

    def __call__(self, *args, **kwargs):
        return self.dispatcher()(*args, **kwargs)

    def __getattr__(self, name: str):
        if name == "py_func":
            return self.py_function
        if name in _DISPATCHER_ATTRIBUTES:
            return getattr(self.dispatcher(), name)
        raise AttributeError(name)  # (so that a look for ``cache_clear`` compiles nothing)

    def __repr__(self) -> str:
        state = "compiled" if self._dispatcher is not None else "not yet compiled"
        return f"<gpusim kernel {self.__module__}.{self.__qualname__} ({state})>"


def njit(fn: Callable | None = None, **options) -> Kernel | Callable[[Callable], Kernel]:
    """``numba.njit`` with the same options, deferred to the first call (``Kernel``); used bare
    (``@njit``) or with options (``@njit(cache=True)``)."""
    if fn is not None:
        return Kernel(fn, options)
    return lambda f: Kernel(f, options)


def _names(code: types.CodeType) -> set[str]:
    """The global names ``code`` reads, its nested functions' included."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _bind_callees(fn: Callable) -> None:
    """Every ``Kernel`` ``fn``'s globals or closure hold, replaced there by its dispatcher (and
    ``prange`` by numba's)."""
    g = fn.__globals__
    names = _names(fn.__code__)
    for name in names:
        value = g.get(name)
        if isinstance(value, Kernel):
            g[name] = value.dispatcher()
        elif value is prange:
            import numba

            g[name] = numba.prange
        elif isinstance(value, types.ModuleType):  # ``mod.kernel``: the names read include it
            for attr in names:
                inner = getattr(value, attr, None)
                if isinstance(inner, Kernel):
                    setattr(value, attr, inner.dispatcher())
    for cell in fn.__closure__ or ():
        try:
            value = cell.cell_contents
        except ValueError:  # an empty cell
            continue
        if isinstance(value, Kernel):
            cell.cell_contents = value.dispatcher()
