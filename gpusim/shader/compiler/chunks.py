"""A kernel's per-pixel statements cut into segments and chunks that numba compiles in linear
time.

numba's compile time grows with the square of a function's length (500 straight lines of
arithmetic take about 4 s, 2,000 about 90 s), so a shader of many ops is not one function:
its statements, once the unused ones are dropped (a constant read's four lanes where one is
read), are cut between top-level statements (a loop stays whole) into chunks of at most
``CHUNK_LINES``, each a function looping over one row of pixels. A value one chunk makes and a
later one reads passes through ``R`` (one float32 row per value); the fetch, a0 and branch
counters, the same for every pixel (no control flow depends on a pixel), through ``CNT``. A
fetch outside any shader loop is a segment of its own, one call over the row
(``samplers.row_...``, the fetch inlined in its loop) between the loops over the row that
compute its coordinate and read its texels. The kernel calls the chunks row after row.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

CHUNK_LINES = 120
NAME = re.compile(r"\b(?:[vqcinf]\d+_\d+|b\d+|n\d+|r_|row|hs|hb)\b")
_ASSIGN = re.compile(r"^([vqcin]\d+_\d+|b\d+|n\d+) = (.*)$")
COUNTER = re.compile(r"\b(fe|na\d+|nb\d+)\b")


@dataclass
class Stmt:
    """One line of the pixel body: its loop depth, its text, and whether it begins what one op
    (or read, loop, branch) wrote: a fetch's lines and the temporaries they share stay together."""

    depth: int
    text: str
    start: bool = True

    @property
    def pure_target(self) -> str | None:
        m = _ASSIGN.match(self.text)
        return m.group(1) if m else None

    def uses(self) -> list[str]:
        rhs = self.text.split(" = ", 1)[1] if self.pure_target else self.text
        return NAME.findall(rhs)

    @property
    def row(self) -> list[str] | None:
        """A row fetch's fields (``codegen``: ROW sampler u v fetch texture f0 f1 f2 f3), else None."""
        return self.text.split()[1:] if self.text.startswith("ROW ") else None

    def defs(self) -> list[str]:
        if self.row:
            return self.row[5:]
        if self.pure_target:
            return [self.pure_target]
        if " = " in self.text and "[" not in self.text.split(" = ", 1)[0]:
            return [n.strip() for n in self.text.split(" = ", 1)[0].split(",")]
        return []


def prune(stmts: list[Stmt]) -> list[Stmt]:
    """Drop every pure assignment whose value nothing reads, until none is left."""
    while True:
        used: dict[str, int] = {}
        for s in stmts:
            for n in s.uses():
                used[n] = used.get(n, 0) + 1
        kept: list[Stmt] = []
        starts = False  # a dropped statement began its unit: the next kept one of it does
        for s in stmts:
            if s.pure_target is None or used.get(s.pure_target, 0):
                kept.append(Stmt(s.depth, s.text, s.start or starts) if starts and s.depth == 0 else s)
                starts = False
            elif s.start and s.depth == 0:
                starts = True
        if len(kept) == len(stmts):
            return kept
        stmts = kept


def units(stmts: list[Stmt]) -> list[list[Stmt]]:
    """Top-level statements, a loop with its body as one."""
    out: list[list[Stmt]] = []
    for s in stmts:
        if (s.depth == 0 and s.start) or not out or out[-1][0].row:
            out.append([s])
        else:
            out[-1].append(s)
    return out


def segments(stmts: list[Stmt]) -> list[list[Stmt]]:
    """Runs of units done pixel by pixel, each row fetch a segment of its own."""
    out: list[list[Stmt]] = []
    for u in units(stmts):
        if u[0].row or not out or out[-1][0].row:
            out.append(list(u))
        else:
            out[-1].extend(u)
    return out


def chunked(segs: list[list[Stmt]], limit: int = CHUNK_LINES) -> list[list[int]]:
    """Segment indices grouped into chunks of at most ``limit`` lines (a longer segment alone)."""
    chunks: list[list[int]] = [[]]
    size = 0
    for k, seg in enumerate(segs):
        if chunks[-1] and size + len(seg) > limit:
            chunks.append([])
            size = 0
        chunks[-1].append(k)
        size += len(seg)
    return chunks


def _pixel_segment(seg: list[Stmt], need: list[str], keep: list[str], slot: dict[str, int],
                   counters: list[str]) -> list[str]:
    """A segment's loop over the row: its counters, reads of earlier values, its statements,
    the values later segments read written to ``R``."""
    text = "\n".join(s.text for s in seg)
    names = set(NAME.findall(text))
    mine = [c for c in counters if re.search(rf"\b{c}\b", text)]
    out = []
    if {"hs", "hb"} & names:
        out += ["hs = np.empty(1, np.float32)", "hb = hs.view(np.uint32)"]
    out += [f"{c}_s = CNT[{counters.index(c)}]" for c in mine] + [f"{c}_e = {c}_s" for c in mine]
    out.append("for x in range(R.shape[1]):")
    body = ["row = rows[y, x]"] if "row" in names else []
    body += [f"{c} = {c}_s" for c in mine]
    for n in sorted(n for n in names if re.fullmatch(r"i\d+_\d+", n)):
        idx, lane = n[1:].split("_")
        body.append(f"{n} = I{idx}[y, x, {lane}]")
    body += [f"{n} = R[{slot[n]}, x] != 0" if n.startswith("b") else f"{n} = R[{slot[n]}, x]" for n in need]
    body += ["    " * s.depth + s.text for s in seg]
    body += [f"R[{slot[n]}, x] = np.float32({n})" if n.startswith("b") else f"R[{slot[n]}, x] = {n}"
             for n in keep]
    body += [f"{c}_e = {c}" for c in mine]
    out += ["    " + line for line in body]
    out += [f"CNT[{counters.index(c)}] = {c}_e" for c in mine]
    return out


def _row_segment(stmt: Stmt, slot: dict[str, int], counters: list[str]) -> list[str]:
    fn, u, v, k, tex, *outs = stmt.row
    fe = f"CNT[{counters.index('fe')}]"
    return [f"{fn}(R[{slot[u]}], R[{slot[v]}], FB[{k}, 0], FB[{k}, 1], FB[{k}, 2], FB[{k}, 3], "
            f"np.int64(FB[{k}, 0]), np.int64(FB[{k}, 1]), {tex}, BC[{k}, 0], BC[{k}, 1], BC[{k}, 2], "
            f"BC[{k}, 3], CU[{fe}, y], CV[{fe}, y], " + ", ".join(f"R[{slot[o]}]" for o in outs) + ")",
            f"{fe} += 1"]


def module_body(stmts: list[Stmt], arguments: list[str]) -> str:
    """The chunk functions and ``kernel`` (``arguments`` its parameters, after which each chunk
    takes the row ``y``, ``R`` and ``CNT``): a chunk runs its segments one after another over
    the row, a row fetch as one call; values between segments pass through ``R``, interpolants
    are read from their ``I`` arrays wherever used."""
    segs = segments(prune(stmts))
    defined_in: dict[str, int] = {}
    for k, seg in enumerate(segs):
        for s in seg:
            for n in s.defs():
                defined_in.setdefault(n, k)
    slot: dict[str, int] = {}
    needs: list[list[str]] = []
    for k, seg in enumerate(segs):
        own: set[str] = set()
        need: list[str] = []
        for s in seg:
            for n in s.uses():
                if n in ("row", "hs", "hb") or n in own or n.startswith("i"):
                    continue
                if defined_in.get(n, k) < k and n not in need:
                    need.append(n)
                    slot.setdefault(n, len(slot))
            own.update(s.defs())
        needs.append(need)
    for seg in segs:
        if seg[0].row:
            for n in seg[0].defs():
                slot.setdefault(n, len(slot))
    counters = sorted({c for seg in segs for s in seg for c in COUNTER.findall(s.text)} |
                      ({"fe"} if any(seg[0].row for seg in segs) else set()), key=lambda c: (len(c), c))
    src: list[str] = []
    params = ", ".join(arguments + ["y", "R", "CNT"])
    groups = chunked(segs)
    for g, members in enumerate(groups):
        src += ["", "", "@njit(cache=True, error_model='numpy')", f"def chunk{g}({params}):"]
        for k in members:
            seg = segs[k]
            if seg[0].row:
                lines = _row_segment(seg[0], slot, counters)
            else:
                later = {n for j in range(k + 1, len(segs)) for n in needs[j]}
                keep = sorted(later & {d for s in seg if s.depth == 0 for d in s.defs()}, key=slot.get)
                lines = _pixel_segment(seg, needs[k], keep, slot, counters)
            src += ["    " + line for line in lines]
    src += ["", "", "@njit(cache=True, error_model='numpy')", f"def kernel({', '.join(arguments)}):",
            f"    R = np.empty(({max(len(slot), 1)}, rows.shape[1]), np.float32)",
            f"    CNT = np.zeros({max(len(counters), 1)}, np.int64)",
            "    for y in range(rows.shape[0]):",
            "        CNT[:] = 0"]
    src += [f"        chunk{g}({params})" for g in range(len(groups))]
    return "\n".join(src) + "\n"
