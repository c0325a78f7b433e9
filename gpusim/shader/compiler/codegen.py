"""The source of a recorded shader's kernel: one loop over the draw's pixels computing every op
of the ``Program`` in scalar registers, in program order.

Each op's lanes are float32 locals (``v<op>_<lane>``), a constant read's ``q<read>_<lane>``
(its register, and its array's length, read from the kernel's ``CR`` argument: a light array of
another length moves the registers after it, not the kernel), a loop's carried value ``c<carry>_<lane>``; a loop is a loop (its count, start and step read from
the kernel's ``LP`` argument, so draws that differ only in them share the kernel), a branch
computes both sides for every pixel and selects, as the interpreter does. The arithmetic is
``scalar_ops``' and the fetches ``samplers``' (``sample.fetch_texel`` per sampler state) and
``sample.pcf_texel``, with their
coordinate state (bound size, offset) read from ``FB`` per fetch op. What the costing reads is
written as the interpreter records it: each executed fetch's texel coordinates (``CU``, ``CV``,
one row per entry in execution order), each a0 read's register per run (``A<read id>``) and
each branch's condition per run (``M<branch>``).

The source depends only on the DAG's structure and on ``alu_fp16`` (the fp16 stores), never
on constant values, loop counts, sizes or coordinates: it is the kernel's cache key
(``cache``).
"""
from __future__ import annotations

from dataclasses import dataclass

from gpusim.shader import ir
from gpusim.shader.backend import LANES
from gpusim.shader.compiler.chunks import Stmt, module_body
from gpusim.shader.compiler.samplers import sampler_name
from gpusim.shader.compiler.record import CARRY, CREAD, Program, Unsupported
from gpusim.shader.fetch_swizzle import selects

_COMPARE = {"slt": "<", "sle": "<=", "sgt": ">", "sge": ">=", "seq": "==", "sne": "!="}
_UNARY = {"frc": "f_frc", "rcp": "f_rcp", "rsq": "f_rsq", "log": "f_log", "exp": "f_exp",
          "sat": "f_sat", "abs": "abs"}
_HEADER = """import numpy as np
from gpusim.shader.jit import njit
from gpusim.shader.compiler.scalar_ops import (ONE, ZERO, a0_index, clamp_register, f_exp,
    f_frc, f_log, f_max, f_min, f_mova, f_rcp, f_rsq, f_sat, to_half)
from gpusim.shader.sample import pcf_texel
"""


@dataclass(frozen=True)
class Layout:
    """What the kernel's arguments hold, in order: the interpolants read (trace index each), the
    texture slots (texture name each), the export targets (with their lanes), the fetch ops (op
    id each, a row of ``FB`` and of the borders), the a0 read ids and the branch ids."""

    interps: tuple[int, ...]
    textures: tuple[str, ...]
    targets: tuple[tuple[int, int], ...]
    fetches: tuple[int, ...]
    a0_reads: tuple[int, ...]
    branches: tuple[int, ...]

    def arguments(self) -> list[str]:
        return (["consts", "rows", "LP", "FB", "BC", "CR"] + [f"I{k}" for k in self.interps]
                + [f"T{k}" for k in range(len(self.textures))]
                + [f"O{t}" for t, _ in self.targets] + ["CU", "CV"]
                + [f"A{r}" for r in self.a0_reads] + [f"M{b}" for b in self.branches])


def _float(x: float) -> str:
    return f"np.float32({float(x)!r})"


class _Writer:
    def __init__(self, prog: Program, alu_fp16: bool):
        self.p, self.fp16 = prog, alu_fp16
        self.select_branch = prog.select_branch
        self.lines: list[str] = []
        self.depth = 3
        self.interps: list[int] = []
        self.textures: list[str] = []
        self.targets: dict[int, int] = {}
        self.fetches: list[int] = []
        self.a0_reads: list[int] = []
        self.starts: set[int] = set()
        self.samplers: list[str] = []  # the ``samplers`` functions the fetches call
        self.loop_of = {op.id: op.loop for op in prog.ops}
        self.parent = {lp.id: lp.parent for lp in prog.trace.loops}

    def emit(self, line: str) -> None:
        self.lines.append("    " * self.depth + line)

    def begin(self) -> None:
        """The next line begins a new op's (read's, loop's, branch's) lines."""
        self.starts.add(len(self.lines))

    # -- operands -----------------------------------------------------------------------------
    def _encloses(self, outer, inner) -> bool:
        while inner is not None and inner != outer:
            inner = self.parent[inner]
        return inner == outer

    def lane(self, s: ir.Src, j: int, at_loop) -> str:
        lane = LANES.index(s.swizzle[j])
        if s.kind == "op":
            if not self._encloses(self.loop_of[s.ref], at_loop):
                raise Unsupported("a loop body's value read after the loop but not returned")
            name = f"v{s.ref}_{lane}"
        elif s.kind == "interp":
            if s.ref not in self.interps:
                self.interps.append(s.ref)
            name = f"i{s.ref}_{lane}"
        elif s.kind == CARRY:
            name = f"c{s.ref}_{lane}"
        elif s.kind == CREAD:
            name = f"q{s.ref}_{lane}"
        else:
            raise Unsupported(f"an operand of kind {s.kind}")
        return f"(-{name})" if s.neg else name

    def lanes_of(self, s: ir.Src, n: int, at_loop) -> list[str]:
        """Lane k of ``s`` for k < n, a one-lane operand replicated (the ALUs' broadcast)."""
        return [self.lane(s, k if s.comps == n else 0, at_loop) for k in range(n)]

    # -- statements ---------------------------------------------------------------------------
    def result(self, op: ir.Op, exprs: list[str], stored: bool = True) -> None:
        for k, e in enumerate(exprs):
            if stored and op.half and self.fp16:
                e = f"to_half({e}, hs, hb)"
            self.emit(f"v{op.id}_{k} = {e}")

    def op(self, op: ir.Op) -> None:
        code, at = op.opcode, op.loop
        if code == "tfetch":
            return self.fetch(op)
        if code == "export":
            return self.export(op)
        srcs = op.srcs
        if code in ("add", "mul", "mad", "min", "max", "cmp", "cnd") or code in _COMPARE:
            n = max(s.comps for s in srcs)
            ls = [self.lanes_of(s, n, at) for s in srcs]
            form = {"add": "{0} + {1}", "mul": "{0} * {1}", "mad": "{0} * {1} + {2}",
                    "min": "f_min({0}, {1})", "max": "f_max({0}, {1})",
                    "cmp": "({1} if {0} >= ZERO else {2})", "cnd": "({1} if {0} != ZERO else {2})"}
            f = form.get(code) or "(ONE if {0} %s {1} else ZERO)" % _COMPARE[code]
            return self.result(op, [f.format(*(l[k] for l in ls)) for k in range(n)])
        if code in ir.REDUCING:
            lanes = ir.REDUCING[code]
            n = max(min(s.comps, lanes) for s in srcs)
            a, b = ([self.lane(s, k if min(s.comps, lanes) == n else 0, at) for k in range(n)] for s in srcs)
            return self.result(op, [" + ".join(f"{x} * {y}" for x, y in zip(a, b))])
        if code in ("nrm", "nrm2"):
            n = 3 if code == "nrm" else 2
            a = [self.lane(srcs[0], k, at) for k in range(n)]
            self.emit(f"n{op.id} = f_rsq({' + '.join(f'{x} * {x}' for x in a)})")
            return self.result(op, [f"{x} * n{op.id}" for x in a])
        if code == "div":
            a = self.lanes_of(srcs[0], srcs[0].comps, at)
            return self.result(op, [f"{x} * f_rcp({self.lane(srcs[1], 0, at)})" for x in a])
        if code in _UNARY:
            fn = _UNARY[code]
            return self.result(op, [f"{fn}({x})" for x in self.lanes_of(srcs[0], srcs[0].comps, at)])
        if code in ("mov", "half"):
            a = self.lanes_of(srcs[0], srcs[0].comps, at)
            return self.result(op, [f"to_half({x}, hs, hb)" if code == "half" and self.fp16 else x
                                    for x in a])
        if code == "mova":
            return self.result(op, [f"f_mova({self.lane(srcs[0], 0, at)})"])
        if code == "scale":
            k = _float(op.scale)
            return self.result(op, [f"{x} * {k}" for x in self.lanes_of(srcs[0], srcs[0].comps, at)])
        if code == "combine":
            parts = [x for s in srcs for x in self.lanes_of(s, s.comps, at)]
            return self.result(op, parts, stored=False)
        if code == "select":
            bid = self.select_branch[op.id]
            t, e = (self.lanes_of(s, op.comps, at) for s in srcs)
            return self.result(op, [f"({a} if b{bid} else {b})" for a, b in zip(t, e)], stored=False)
        raise Unsupported(f"opcode {code}")

    def fetch(self, op: ir.Op) -> None:
        b = op.texture
        if b.levels > 1:
            raise Unsupported("a fetch of a mip-mapped texture")
        if b.name not in self.textures:
            self.textures.append(b.name)
        slot = self.textures.index(b.name)
        k = len(self.fetches)
        self.fetches.append(op.id)
        s, at = op.srcs[0], op.loop
        if s.comps < (3 if op.compare else 2):
            raise Unsupported("a fetch coordinate of too few lanes")
        u, v = self.lane(s, 0, at), self.lane(s, 1, at)
        state = f"FB[{k}, 0], FB[{k}, 1], FB[{k}, 2], FB[{k}, 3], np.int64(FB[{k}, 0]), np.int64(FB[{k}, 1])"
        if op.compare:
            self.emit(f"cu_, cv_, pv_ = pcf_texel({u}, {v}, {self.lane(s, 2, at)}, {state}, T{slot})")
            texel = ["pv_"]
        else:
            bil = op.filter in ("bilinear", "trilinear")
            fn = sampler_name(bil, op.address, bool(op.signed))
            if at is None:
                fn_used = f"row_{fn}"
            else:
                fn_used = fn
            if fn_used not in self.samplers:
                self.samplers.append(fn_used)
            if at is None:  # a fetch of the whole row at once (``chunks``: a row statement)
                self.emit(f"v{op.id}_8 = {u}")
                self.emit(f"v{op.id}_9 = {v}")
                self.begin()
                self.emit(f"ROW row_{fn} v{op.id}_8 v{op.id}_9 {k} T{slot} "
                          + " ".join(f"f{op.id}_{c}" for c in range(4)))
                self.begin()
                texel = [f"f{op.id}_{c}" for c in range(b.format.channels)]
            else:
                self.emit(f"cu_, cv_, t0_, t1_, t2_, t3_ = {fn}({u}, {v}, {state}, "
                          f"T{slot}, BC[{k}, 0], BC[{k}, 1], BC[{k}, 2], BC[{k}, 3])")
                texel = [f"t{c}_" for c in range(b.format.channels)]
            if op.exp_bias:
                texel = [f"{t} * {_float(2.0 ** op.exp_bias)}" for t in texel]
        if op.compare or at is not None:
            self.emit("CU[fe, y, x] = cu_")
            self.emit("CV[fe, y, x] = cv_")
            self.emit("fe += 1")
        if op.compare:
            exprs = texel
        else:
            exprs = [texel[LANES.index(c)] if c not in "01" else ("ONE" if c == "1" else "ZERO")
                     for c in selects(op)]
        self.result(op, exprs)

    def export(self, op: ir.Op) -> None:
        if op.loop is not None:
            raise Unsupported("an export in a loop")
        t = op.target
        if self.targets.get(t, op.comps) != op.comps:
            raise Unsupported("one target exported at two widths")
        self.targets[t] = op.comps
        for k, x in enumerate(self.lanes_of(op.srcs[0], op.comps, op.loop)):
            self.emit(f"O{t}[y, x, {k}] = {x}")

    def cread(self, k: int) -> None:
        r = self.p.reads[k]
        if r.mode == "static":
            at = f"CR[{k}, 0]"
        elif r.mode == "aL":
            self.emit(f"r_ = CR[{k}, 0] + clamp_register(aL{r.loop} + {r.offset}, CR[{k}, 1])")
            at = "r_"
        else:
            self.emit(f"r_ = a0_index(v{r.mova}_0, {float(r.offset)!r}, CR[{k}, 1])")
            if r.read_id not in self.a0_reads:
                self.a0_reads.append(r.read_id)
            self.emit(f"A{r.read_id}[na{r.read_id}, y, x] = r_")
            self.emit(f"na{r.read_id} += 1")
            at = f"CR[{k}, 0] + r_"
        for lane in range(4):
            self.emit(f"q{k}_{lane} = consts[row, {at}, {lane}]")

    def loop(self, lid: int) -> None:
        lp = self.p.trace.loops[lid]
        for c in self.p.carries:
            if c.loop == lid:
                for lane, x in enumerate(self.lanes_of(c.init, c.comps, lp.parent)):
                    self.emit(f"c{c.id}_{lane} = {x}")
        self.emit(f"for t{lid} in range(LP[{lid}, 0]):")
        self.depth += 1
        self.emit(f"aL{lid} = LP[{lid}, 1] + t{lid} * LP[{lid}, 2]")
        if lp.bound == "uniform":
            self.emit(f"v{lp.counter}_0 = np.float32(aL{lid})")

    def end(self, lid: int) -> None:
        carried = [c for c in self.p.carries if c.loop == lid]
        for c in carried:
            for lane, x in enumerate(self.lanes_of(self.p.results[c.id], c.comps, lid)):
                self.emit(f"n{c.id}_{lane} = {x}")
        for c in carried:
            for lane in range(c.comps):
                self.emit(f"c{c.id}_{lane} = n{c.id}_{lane}")
        self.depth -= 1

    def branch(self, bid: int) -> None:
        loop = next(b.loop for b in self.p.trace.branches if b.id == bid)
        self.emit(f"b{bid} = {self.lane(self.p.branch_conds[bid], 0, loop)} >= ZERO")
        self.emit(f"M{bid}[nb{bid}, y, x] = b{bid}")
        self.emit(f"nb{bid} += 1")


def kernel_source(prog: Program, alu_fp16: bool) -> tuple[str, Layout]:
    """The kernel's module source (its function is ``kernel``) and the layout of its arguments."""
    w = _Writer(prog, alu_fp16)
    ops = {op.id: op for op in prog.ops}
    for kind, ref in prog.events:
        w.begin()
        if kind == "op":
            w.op(ops[ref])
        elif kind == "cread":
            w.cread(ref)
        elif kind == "loop":
            w.loop(ref)
        elif kind == "end":
            w.end(ref)
        else:
            w.branch(ref)
    branches = tuple(b.id for b in prog.trace.branches)
    layout = Layout(tuple(w.interps), tuple(w.textures), tuple(sorted(w.targets.items())),
                    tuple(w.fetches), tuple(w.a0_reads), branches)
    key = (tuple(w.lines), frozenset(w.starts), tuple(layout.arguments()), tuple(sorted(w.samplers)))
    source = _SOURCES.get(key)
    if source is None:
        stmts = [Stmt(len(line) - len(line.lstrip(" ")) - 12 >> 2, line.strip(), k in w.starts)
                 for k, line in enumerate(w.lines)]
        imports = f"from gpusim.shader.compiler.samplers import {', '.join(sorted(w.samplers))}\n" if w.samplers else ""
        source = _SOURCES[key] = _HEADER + imports + module_body(stmts, layout.arguments())
    return source, layout


_SOURCES: dict[tuple, str] = {}
"""Module sources by the pixel body's lines and the kernel's arguments: draws of one shader
(every tile's light draws, a sweep's points) cut and chunk one body once (``module_body``)."""
