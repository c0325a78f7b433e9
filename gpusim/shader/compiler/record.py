"""A shader run once as the trace runs it, keeping what a compiled kernel needs beside the DAG.

``RecordBackend`` is ``TraceBackend`` with three more records, each made by giving the shader
placeholder operands where the trace's would not say enough, then put back:

- every constant read is a placeholder (kind ``cread``) naming its read: a static register, an
  ``aL + k`` read of an array (and which loop's counter), or an a0 read (its array, offset and
  read id), so the kernel reads each where the shader read it;
- a loop's carried values are placeholders (kind ``carry``) in its body, and so are its results
  after it: the trace names the initial values in both places (a body traced once cannot say
  "the value of the last trip"), the kernel needs a variable;
- the values of the constant registers, which the trace declares but does not hold.

``record_program`` returns the ``Program``: its ops (placeholders kept) and events in program
order for ``codegen``, and ``trace``, the placeholders put back: the DAG ``TraceBackend`` gives,
op for op (``tests/shader/test_compiler.py`` checks it on every built-in shader), which the
schedulers cost. A construct the compiler leaves to the interpreter raises ``Unsupported``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from gpusim.shader import ir
from gpusim.shader.backend import LANES, AddressIndex, LoopIndex, Val, check_bound, clamp_index
from gpusim.shader.ir import Src
from gpusim.shader.tracing import TraceBackend

CARRY, CREAD = "carry", "cread"


class Unsupported(Exception):
    """A shader construct the compiler does not compile: the interpreter evaluates the draw."""


@dataclass(frozen=True)
class ConstRead:
    """One constant read: ``mode`` static (``register``), ``aL`` (array at ``register`` of
    ``registers``, index the counter of ``loop`` plus ``offset``) or ``a0`` (array at
    ``register`` of ``registers``, index op ``mova``'s value plus ``offset``, ``read_id``)."""

    mode: str
    register: int
    registers: int = 1
    offset: int = 0
    loop: int = -1
    mova: int = -1
    read_id: int = -1
    traced: Src = Src("const", 0)  # the operand TraceBackend gives for it
    at_loop: int | None = None  # the loop the read sits in (its runs: that loop's trips)


@dataclass(frozen=True)
class Carry:
    """A value a loop carries from trip to trip: ``init`` before the first, ``comps`` lanes."""

    id: int
    loop: int
    init: Src
    comps: int


@dataclass
class Program:
    """A recorded shader: ``ops`` with placeholders, ``events`` in program order (("op", id),
    ("cread", k), ("loop", loop id), ("end", loop id), ("branch", branch id)), the reads,
    carries and each loop's results (carry id -> the body's operand for it), the constant
    registers' values (registers x 4), and ``trace``, the DAG with the placeholders put back."""

    trace: ir.Trace
    ops: list[ir.Op]
    events: list[tuple[str, int]]
    reads: list[ConstRead]
    carries: list[Carry]
    results: dict[int, Src]
    const_values: np.ndarray
    branch_conds: dict[int, Src] = field(default_factory=dict)
    select_branch: dict[int, int] = field(default_factory=dict)  # select op id -> its branch
    arrays: dict[int, tuple[int, int]] = field(default_factory=dict)
    """id of the values a constant array was given -> (its first register, its registers): where
    a batched evaluation puts each draw's own values of that array (``run.batched_constants``)."""


def _leaves(tree, out: list) -> bool:
    """The ``Val`` leaves of a loop's carried value (a Val, None, or tuples and lists of
    them); False for anything else."""
    if tree is None:
        return True
    if isinstance(tree, Val):
        out.append(tree)
        return True
    if isinstance(tree, (tuple, list)):
        return all(_leaves(t, out) for t in tree)
    return False


def _rebuild(tree, vals: iter):
    if tree is None:
        return None
    if isinstance(tree, Val):
        return next(vals)
    return type(tree)(_rebuild(t, vals) for t in tree)


def compose(base: Src, s: Src) -> Src:
    """Operand ``s`` of a placeholder for ``base``, as an operand of what ``base`` reads: the
    swizzles composed as ``TraceBackend.swizzle`` composes them, the negations combined."""
    swz = "".join(base.swizzle[min(LANES.index(c), len(base.swizzle) - 1)] for c in s.swizzle)
    return replace(base, swizzle=swz, neg=base.neg != s.neg)


class RecordBackend(TraceBackend):
    """``TraceBackend`` keeping constant values, reads and loop carries (module docstring)."""

    def __init__(self, name, textures):
        super().__init__(name, textures)
        self.events: list[tuple[str, int]] = []
        self.reads: list[ConstRead] = []
        self.carries: list[Carry] = []
        self.results: dict[int, Src] = {}
        self.values: dict[int, np.ndarray] = {}
        self.select_branch: dict[int, int] = {}
        self.arrays: dict[int, tuple[int, int]] = {}

    def _emit(self, opcode, comps, srcs, **kw):
        oid = super()._emit(opcode, comps, srcs, **kw)
        self.events.append(("op", oid))
        return oid

    def consts(self, name, values):
        if np.asarray(values).ndim == 3:
            raise Unsupported("batched constants")
        arr = super().consts(name, values)
        self.arrays[id(values)] = (arr.register, len(arr))
        for k, row in enumerate(arr.values):
            self.values[arr.register + k] = row
        return arr

    def _read(self, read: ConstRead) -> Val:
        read = replace(read, at_loop=self._cur_loop())
        k = len(self.reads)
        self.reads.append(read)
        self.events.append(("cread", k))
        return Val(self, Src(CREAD, k, "xyzw"), 4)

    def const_read(self, arr, index):
        traced = super().const_read(arr, index).data
        if isinstance(index, LoopIndex):
            return self._read(ConstRead("aL", arr.register, len(arr), index.offset, loop=index.loop,
                                        traced=traced))
        if isinstance(index, AddressIndex):
            mova = index.reg.data
            if mova.kind != "op":
                raise Unsupported("an a0 read of no mova result")
            return self._read(ConstRead("a0", arr.register, len(arr), index.offset, mova=mova.ref,
                                        read_id=traced.read_id, traced=traced))
        return self._read(ConstRead("static", arr.register + clamp_index(int(index), len(arr)),
                                    traced=traced))

    def _traced_kind(self, s: Src) -> str:
        """The kind of the operand ``TraceBackend`` would hold where this one is: a read's is
        ``const``; a carry inside its loop is its initial value's."""
        inside = set(self._loop_stack)
        while s.kind == CARRY:
            c = self.carries[s.ref]
            if c.loop in inside:
                s = c.init
            else:
                s = self.results[c.id]
                inside.add(c.loop)
        return "const" if s.kind == CREAD else s.kind

    def _open_branch(self, bid, cond):
        if self._traced_kind(cond.data) != "op":
            cond = self.mov(cond)
        self.trace.branches.append(ir.Branch(bid, cond.data, self._cur_loop()))
        self.events.append(("branch", bid))

    def _select(self, bid, then_v, else_v):
        out = super()._select(bid, then_v, else_v)
        self.select_branch[out.data.ref] = bid
        return out

    def _side_value(self, v):
        return v if self._traced_kind(v.data) == "op" else self.mov(v)

    def loop(self, count, body, init, start=0, step=1, bound="aL"):
        """As ``TraceBackend.loop``, the body given placeholders for its carried values and the
        caller placeholders for the loop's results."""
        check_bound(bound)
        self._no_branch("a loop")
        leaves: list[Val] = []
        if not _leaves(init, leaves):
            raise Unsupported("a loop carrying a value that is not a shader value")
        lid = len(self.trace.loops)
        lp = ir.Loop(lid, int(count), int(start), int(step), self._cur_loop(), bound)
        self.trace.loops.append(lp)
        counter = self.mov(float(start)) if bound == "uniform" else None
        first = len(self.carries)
        for v in leaves:
            self.carries.append(Carry(len(self.carries), lid, v.data, v.comps))
        held = [Val(self, Src(CARRY, c.id, LANES[:c.comps]), c.comps) for c in self.carries[first:]]
        self.events.append(("loop", lid))
        self._loop_stack.append(lid)
        try:
            out = body(LoopIndex(lid, 0) if counter is None else counter, _rebuild(init, iter(held)))
            if counter is not None:
                inc = self.add(counter, float(step))
                self.trace.loops[lid] = replace(lp, counter=counter.data.ref, increment=inc.data.ref)
        finally:
            self._loop_stack.pop()
        got: list[Val] = []
        if not _leaves(out, got) or len(got) != len(leaves) or any(
                a.comps != b.comps for a, b in zip(got, leaves)):
            raise Unsupported("a loop whose body returns another shape than it carries")
        for c, v in zip(self.carries[first:], got):
            self.results[c.id] = v.data
        self.events.append(("end", lid))
        return _rebuild(init, iter(Val(self, Src(CARRY, c.id, LANES[:c.comps]), c.comps)
                                   for c in self.carries[first:]))


class _Resolver:
    """Puts the placeholders back: a carry inside its loop is its initial operand, after it
    the body's result for it (itself resolved); a read the operand the trace gives."""

    def __init__(self, rec: RecordBackend):
        self.rec = rec

    def src(self, s: Src, inside: frozenset) -> Src:
        if s.kind == CREAD:
            return compose(self.rec.reads[s.ref].traced, s)
        if s.kind == CARRY:
            c = self.rec.carries[s.ref]
            base = c.init if c.loop in inside else self.rec.results[c.id]
            return compose(self.src(base, inside | {c.loop}), s)
        return s


def _loops_of(trace: ir.Trace, loop: int | None) -> frozenset:
    by_id = {lp.id: lp for lp in trace.loops}
    out = set()
    while loop is not None:
        out.add(loop)
        loop = by_id[loop].parent
    return frozenset(out)


def record_program(name: str, shader, textures: dict[str, ir.TextureBinding], **params) -> Program:
    """Run ``shader`` with ``RecordBackend``: its ``Program`` (module docstring)."""
    rec = RecordBackend(name, textures)
    shader(rec, **params)
    raw = list(rec.trace.ops)
    res = _Resolver(rec)
    resolved = [replace(op, srcs=tuple(res.src(s, _loops_of(rec.trace, op.loop)) for s in op.srcs))
                for op in raw]
    conds = {b.id: b.cond for b in rec.trace.branches}
    branches = [replace(b, cond=res.src(b.cond, _loops_of(rec.trace, b.loop))) for b in rec.trace.branches]
    trace = replace(rec.trace, ops=resolved, branches=branches)
    regs = max(rec.values, default=-1) + 1
    values = np.zeros((max(regs, 1), 4), np.float32)
    for r, row in rec.values.items():
        values[r] = row
    return Program(trace, raw, rec.events, rec.reads, rec.carries, rec.results, values, conds,
                   rec.select_branch, rec.arrays)
