"""The shader language and its back ends: a Python shader written against the API of ``lang``
(``backend``) is traced into a DAG (``tracing``, ``ir``), evaluated on numpy arrays at the
storage formats' precision (``evaluate``, ``alu``, ``evalops``, ``sample``, ``formats``), and
lowered (``lowering``, ``modifiers``, ``expansions``, ``sops``) and scheduled per GPU (``xenos``,
``rsx``) into the program counts the cost model reads. Every numba kernel of the project is
defined with ``jit.njit``, compiled on its first call, so a run that calls none imports no numba.

It imports machines and records only.
"""
