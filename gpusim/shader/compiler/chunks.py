"""A kernel's per-pixel statements cut into chunks that numba compiles in linear time.

numba's compile time grows with the square of a function's length (500 straight lines of
arithmetic take about 4 s, 2,000 about 90 s), so a shader of many ops is not one function:
its statements, once the unused ones are dropped (a constant read's four lanes where one is
read), are cut between top-level statements (a loop stays whole) into chunks of at most
``CHUNK_LINES``, each a function looping over one row of pixels. A value one chunk makes and a
later one reads passes through ``R`` (one float32 row per value); the fetch, a0 and branch
counters, the same for every pixel (no control flow depends on a pixel), through ``CNT``. The
kernel calls the chunks row after row.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

CHUNK_LINES = 120
NAME = re.compile(r"\b(?:[vqcin]\d+_\d+|b\d+|n\d+|r_|row|hs|hb)\b")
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

    def defs(self) -> list[str]:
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
        kept = [s for s in stmts if s.pure_target is None or used.get(s.pure_target, 0)]
        if len(kept) == len(stmts):
            return kept
        stmts = kept


def units(stmts: list[Stmt]) -> list[list[Stmt]]:
    """Top-level statements, a loop with its body as one."""
    out: list[list[Stmt]] = []
    for s in stmts:
        if (s.depth == 0 and s.start) or not out:
            out.append([s])
        else:
            out[-1].append(s)
    return out


def chunked(stmts: list[Stmt], limit: int = CHUNK_LINES) -> list[list[Stmt]]:
    chunks: list[list[Stmt]] = [[]]
    for u in units(stmts):
        if chunks[-1] and len(chunks[-1]) + len(u) > limit:
            chunks.append([])
        chunks[-1].extend(u)
    return chunks


def module_body(stmts: list[Stmt], arguments: list[str], interps: dict[int, int]) -> str:
    """The chunk functions and ``kernel`` (``arguments`` its parameters, after which each chunk
    takes the row ``y``, ``R`` and ``CNT``); ``interps`` (trace index -> lanes) are read from
    their ``I`` arrays wherever used."""
    parts = chunked(prune(stmts))
    defined_in: dict[str, int] = {}
    for k, part in enumerate(parts):
        for s in part:
            for n in s.defs():
                defined_in.setdefault(n, k)
    crossing: dict[str, int] = {}
    loads: list[list[str]] = []
    for k, part in enumerate(parts):
        own = set()
        need = []
        for s in part:
            for n in s.uses():
                if n in ("row", "hs", "hb") or n in own or n.startswith("i"):
                    continue
                if defined_in.get(n, k) < k and n not in need:
                    need.append(n)
                    crossing.setdefault(n, len(crossing))
            own.update(s.defs())
        loads.append(need)
    counters = sorted({c for part in parts for s in part for c in COUNTER.findall(s.text)},
                      key=lambda c: (len(c), c))
    src: list[str] = []
    params = ", ".join(arguments + ["y", "R", "CNT"])
    for k, part in enumerate(parts):
        text = "\n".join(s.text for s in part)
        names = set(NAME.findall(text))
        mine = [c for c in counters if re.search(rf"\b{c}\b", text)]
        src += ["", "", "@njit(cache=True, error_model='numpy')", f"def chunk{k}({params}):"]
        if {"hs", "hb"} & names:
            src += ["    hs = np.empty(1, np.float32)", "    hb = hs.view(np.uint32)"]
        src += [f"    {c}_s = CNT[{counters.index(c)}]" for c in mine]
        src += [f"    {c}_e = {c}_s" for c in mine]
        src.append("    for x in range(R.shape[1]):")
        pre = []
        if "row" in names:
            pre.append("row = rows[y, x]")
        pre += [f"{c} = {c}_s" for c in mine]
        for n in sorted(n for n in names if n.startswith("i") and re.fullmatch(r"i\d+_\d+", n)):
            idx, lane = n[1:].split("_")
            pre.append(f"{n} = I{idx}[y, x, {lane}]")
        for n in loads[k]:
            pre.append(f"{n} = R[{crossing[n]}, x] != 0" if n.startswith("b") else f"{n} = R[{crossing[n]}, x]")
        src += ["        " + line for line in pre]
        src += ["        " + "    " * s.depth + s.text for s in part]
        later = {n for j in range(k + 1, len(parts)) for n in loads[j]}
        for n in sorted(later & {d for s in part if s.depth == 0 for d in s.defs()}, key=crossing.get):
            src.append(f"        R[{crossing[n]}, x] = np.float32({n})" if n.startswith("b")
                       else f"        R[{crossing[n]}, x] = {n}")
        src += [f"        {c}_e = {c}" for c in mine]
        src += [f"    CNT[{counters.index(c)}] = {c}_e" for c in mine]
    src += ["", "", "@njit(cache=True, error_model='numpy')", f"def kernel({', '.join(arguments)}):",
            f"    R = np.empty(({max(len(crossing), 1)}, rows.shape[1]), np.float32)",
            f"    CNT = np.zeros({max(len(counters), 1)}, np.int64)",
            "    for y in range(rows.shape[0]):",
            "        CNT[:] = 0"]
    src += [f"        chunk{k}({params})" for k in range(len(parts))]
    return "\n".join(src) + "\n"
