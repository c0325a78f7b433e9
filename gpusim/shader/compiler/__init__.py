"""The shader compiler: a shader's traced DAG made into one numba kernel over the draw's pixels.

The Python shader stays the one source: ``record`` runs it as the trace does (the DAG the
schedulers read, checked equal to ``TraceBackend``'s) and keeps what the evaluation also needs
(the constant registers' values, what each loop carries, each a0 read's array); ``codegen``
writes the kernel's source, a loop over pixels computing every op in registers with the
interpreter's arithmetic (``scalar_ops``, ``sample.fetch_texel``); ``cache`` compiles it once
per DAG and input kinds, cached across processes; ``run`` calls it and gives what
``EvalBackend`` gives (exports, fetch coordinates, a0 indices, branch masks), or None for a
shader it does not compile, which the interpreter then evaluates.
"""
