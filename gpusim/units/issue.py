"""Event-driven issue of a draw's shaded work: the ``cycle`` fidelity level's kernels.

Xenos (``xenos_issue``): the shaded 64-pixel vectors are dealt round-robin to the SIMDs; a SIMD
holds at most ``resident`` vectors (the GPR rule) and admits the next of its vectors when one
finishes. Each vector walks the scheduled program's clauses in order (loop bodies repeated by
their trips). An ALU clause occupies the vector's SIMD for its clocks; a fetch clause queues at
the texture unit shared by all SIMDs (first come, first served), which is busy for that vector's
fetch clocks, and the data returns ``latency`` after the unit is done with it. Whenever a SIMD's
ALU is free its sequencer issues the oldest resident vector that is ready for an ALU clause, so a
fetch's latency is hidden exactly when other resident vectors have ALU work to fill it. A clause
of no ticks for a vector is one it skips (a dynamic branch's side): a fetch clause so skipped
makes no fetch and waits no latency.

RSX (``rsx_issue``): the shaded quads are dealt round-robin to the quad pipes. A pipe holds at
most ``inflight`` quads; each pass of the fragment program is one trip of a quad around the
pipe (shader unit 1, texture, shader unit 2): it takes an issue slot of ``pass_ticks`` and the
quad can start its next pass ``latency`` after issue. A pass with a texture fetch also waits for
the pipe's texture unit, busy for the quad's fetch clocks (an in-order pipe stalls behind it).
Quads issue oldest first; as every trip takes the same latency that is a FIFO of the quads in
flight, so a pass costs O(1).

Times are integer ticks of ``1 / TICKS_PER_CLK`` clock, so that fractional per-vector texture
clocks (a quarter clock per cache line) add up as the throughput levels add them; callers report
whole clocks (``to_clk``). Everything is deterministic: events at the same tick are taken in
vector order.
"""
from __future__ import annotations

import math

import numpy as np

from gpusim.errors import GpusimError
from gpusim.shader.jit import njit

TICKS_PER_CLK = 960  # [D] fixed-point unit: a multiple of 4, 6, 16 and 96 (lines/clk, eff 0.768)


def to_ticks(clk) -> np.ndarray:
    """Clocks (scalar or array) as whole ticks, rounded up."""
    return np.ceil(np.asarray(clk, dtype=np.float64) * TICKS_PER_CLK - 1e-9).astype(np.int64)


def to_clk(ticks: int) -> int:
    return -(-int(ticks) // TICKS_PER_CLK)


def expand_loops(items, trips: dict) -> list[tuple[int, int]]:
    """(item index, run of its loop body) in execution order: each maximal run of consecutive
    items of the same loop is repeated ``trips[loop]`` times (items carry ``.loop``)."""
    out: list[tuple[int, int]] = []
    i = 0
    while i < len(items):
        loop = items[i].loop
        j = i
        while j < len(items) and items[j].loop == loop and loop is not None:
            j += 1
        if loop is None:
            out.append((i, 0))
            i += 1
            continue
        for k in range(trips[loop]):
            out.extend((c, k) for c in range(i, j))
        i = j
    return out


@njit(cache=True)
def _push(h, n, key):
    h[n] = key
    i = n
    while i > 0:
        parent = (i - 1) // 2
        if h[parent] <= h[i]:
            break
        h[parent], h[i] = h[i], h[parent]
        i = parent
    return n + 1


@njit(cache=True)
def _pop(h, n):
    top = h[0]
    n -= 1
    h[0] = h[n]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= n:
            break
        b = a + 1
        m = b if b < n and h[b] < h[a] else a
        if h[i] <= h[m]:
            break
        h[i], h[m] = h[m], h[i]
        i = m
    return top, n


def check_xenos_range(table, seq, vectors: int, latency_ticks: int) -> None:
    """``xenos_issue`` keys its events ``tick * vectors + vector`` in int64: refuse a draw whose
    fully serial time (every clause of every vector one after another, each fetch waiting its
    latency) could overflow that, rather than return a wrong time."""
    if isinstance(table, np.ndarray):
        per_row = [int(x) for x in table.sum(axis=1)]
    else:
        per_row = [int(np.asarray(t, np.int64).sum()) for t in table]
    uses = np.bincount(np.asarray(seq, np.int64), minlength=len(per_row)) if len(seq) else ()
    serial = sum(int(n) * per_row[r] for r, n in enumerate(uses)) + len(seq) * vectors * int(latency_ticks)
    if (serial + 1) * max(1, vectors) >= 2 ** 63:
        raise GpusimError(f"the draw is too long for the cycle level's event keys ({vectors} vectors, "
                          f"up to {serial // TICKS_PER_CLK} clk): use the vector level")


LOG_FIELDS = ("vector", "unit", "position", "start_tick", "end_tick")  # unit: SIMD, or simds = texture


@njit(cache=True)
def xenos_issue(seq, kind, cost, n_vectors, simds, resident, latency_ticks):
    """Simulate the clauses of ``n_vectors`` vectors on ``simds`` SIMDs and one texture unit.

    ``seq``: the rows of ``cost``/``kind`` each vector executes, in order; ``kind[r]``: 0 ALU,
    1 fetch; ``cost[r, v]``: ticks of row ``r`` for vector ``v`` (ALU: on its SIMD; fetch: on the
    texture unit). Returns (end tick, ALU busy ticks per SIMD, texture busy ticks, waits: ticks
    the SIMDs' ALUs sat idle with resident vectors all waiting on fetches).
    """
    end, alu_busy, tex_busy, waits, _ = xenos_issue_log(seq, kind, cost, n_vectors, simds, resident,
                                                        latency_ticks, np.empty((0, 5), np.int64))
    return end, alu_busy, tex_busy, waits


@njit(cache=True)
def xenos_issue_log(seq, kind, cost, n_vectors, simds, resident, latency_ticks, log):
    """``xenos_issue``, also writing each clause it issues into ``log`` (rows of ``LOG_FIELDS``)
    until ``log`` is full; returns the number of rows written last. The simulation is the same
    whatever ``log``'s size: logging only watches it."""
    n_log = 0
    cap = log.shape[0]
    C = seq.shape[0]
    V = n_vectors
    nxt = np.zeros(V, np.int64)
    ev = np.empty(simds * resident + 1, np.int64)
    n_ev = 0
    rh = np.empty((simds, resident + 1), np.int64)
    rn = np.zeros(simds, np.int64)
    running = np.full(simds, -1, np.int64)
    admitted = np.zeros(simds, np.int64)
    quota = np.zeros(simds, np.int64)
    alu_busy = np.zeros(simds, np.int64)
    idle_since = np.zeros(simds, np.int64)
    waits = 0
    tex_free = 0
    tex_busy = 0
    end = 0
    if C == 0:  # a NULL pixel shader (depth-only draws): nothing to issue
        return end, alu_busy, tex_busy, waits, n_log
    for s in range(simds):
        quota[s] = (V - s + simds - 1) // simds if V > s else 0
        first = min(resident, quota[s])
        for j in range(first):
            n_ev = _push(ev, n_ev, s + j * simds)  # tick 0
        admitted[s] = first
    while n_ev > 0:
        key, n_ev = _pop(ev, n_ev)
        t = key // V
        v = key - t * V
        s = v % simds
        if running[s] == v:
            running[s] = -1
            idle_since[s] = t
        if nxt[v] == C:
            if t > end:
                end = t
            if admitted[s] < quota[s]:
                v = s + admitted[s] * simds
                admitted[s] += 1
            else:
                v = -1
        if v >= 0:
            r = seq[nxt[v]]
            while kind[r] == 1 and cost[r, v] == 0 and nxt[v] + 1 < C:
                nxt[v] += 1  # a fetch clause of a branch side the vector skips: no fetch, no wait
                r = seq[nxt[v]]
            if kind[r] == 1 and cost[r, v] == 0:
                nxt[v] += 1
                n_ev = _push(ev, n_ev, t * V + v)
            elif kind[r] == 1:
                start = max(t, tex_free)
                tex_free = start + cost[r, v]
                tex_busy += cost[r, v]
                if n_log < cap:
                    log[n_log, 0], log[n_log, 1], log[n_log, 2] = v, simds, nxt[v]
                    log[n_log, 3], log[n_log, 4] = start, tex_free
                    n_log += 1
                nxt[v] += 1
                n_ev = _push(ev, n_ev, max(tex_free, start + latency_ticks) * V + v)
            else:
                rn[s] = _push(rh[s], rn[s], v)
        if running[s] < 0 and rn[s] > 0:
            w, rn[s] = _pop(rh[s], rn[s])
            r = seq[nxt[w]]
            d = cost[r, w]
            alu_busy[s] += d
            waits += t - idle_since[s]
            if n_log < cap:
                log[n_log, 0], log[n_log, 1], log[n_log, 2] = w, s, nxt[w]
                log[n_log, 3], log[n_log, 4] = t, t + d
                n_log += 1
            nxt[w] += 1
            running[s] = w
            n_ev = _push(ev, n_ev, (t + d) * V + w)
    return end, alu_busy, tex_busy, waits, n_log


def rsx_issue(quad_block, pass_ticks, pass_fetch, fetch_cost, pipes, inflight, latency_ticks):
    """``rsx_kernel``; a one-dimensional ``pass_ticks`` is the same for every block."""
    ticks = np.asarray(pass_ticks, np.int64)
    if ticks.ndim == 1:
        ticks = ticks[:, None]
    return rsx_kernel(np.asarray(quad_block, np.int64), np.ascontiguousarray(ticks),
                      np.asarray(pass_fetch, np.int64), fetch_cost, pipes, inflight, latency_ticks)


@njit(cache=True)
def rsx_kernel(quad_block, pass_ticks, pass_fetch, fetch_cost, pipes, inflight, latency_ticks):
    """Simulate the passes of every quad on ``pipes`` quad pipes.

    ``quad_block[q]``: the 8x8 block of quad ``q`` (its fetch costs); ``pass_ticks[p, b]``:
    issue slot of pass ``p`` for a quad of block ``b`` (one column: the same for every block;
    0: the quad's granule skips the pass, a dynamic branch's side: no slot, no latency);
    ``pass_fetch[p]``: the fetch it does (-1: none); ``fetch_cost[f, b]``: ticks of the pipe's
    texture unit for one quad of block ``b``. Returns (end tick, max over pipes of issue-slot
    ticks, of texture-pass slot ticks, of texture-unit ticks).
    """
    Q = quad_block.shape[0]
    P = pass_ticks.shape[0]
    per_block = pass_ticks.shape[1] > 1
    rq = np.empty(inflight, np.int64)
    rp = np.empty(inflight, np.int64)
    rr = np.empty(inflight, np.int64)
    end = 0
    slot_max = 0
    tex_slot_max = 0
    tex_max = 0
    for pipe in range(pipes):
        nq = (Q - pipe + pipes - 1) // pipes if Q > pipe else 0
        if nq == 0 or P == 0:
            continue
        first = min(inflight, nq)
        for j in range(first):
            rq[j] = pipe + j * pipes
            rp[j] = 0
            rr[j] = 0
        head = 0
        count = first
        admitted = first
        pipe_free = 0
        tex_free = 0
        slot = 0
        tex_slot = 0
        tex = 0
        while count > 0:
            q = rq[head]
            p = rp[head]
            ready = rr[head]
            head = head + 1 if head + 1 < inflight else 0
            count -= 1
            col = quad_block[q] if per_block else 0
            while p < P and pass_ticks[p, col] == 0:
                p += 1
            if p < P:
                ticks = pass_ticks[p, col]
                t = max(pipe_free, ready)
                f = pass_fetch[p]
                if f >= 0:
                    t = max(t, tex_free)
                    c = fetch_cost[f, quad_block[q]]
                    tex_free = t + c
                    tex += c
                    tex_slot += ticks
                pipe_free = t + ticks
                slot += ticks
                ready = t + latency_ticks
            if p + 1 >= P:
                if ready > end:
                    end = ready
                if admitted == nq:
                    continue
                q = pipe + admitted * pipes
                admitted += 1
                p = -1
            tail = head + count
            if tail >= inflight:
                tail -= inflight
            rq[tail] = q
            rp[tail] = p + 1
            rr[tail] = ready
            count += 1
        slot_max = max(slot_max, slot)
        tex_slot_max = max(tex_slot_max, tex_slot)
        tex_max = max(tex_max, tex)
    return end, slot_max, tex_slot_max, tex_max


def rsx_inflight(latency_clk: float, occupancy: float, per_latency_clk: float) -> int:
    """Quads a pipe holds: ``per_latency_clk`` per clock of the texture latency at full
    occupancy (the machine's ``quads_in_flight_per_latency_clk``), scaled by the register rule."""
    return max(1, math.floor(occupancy * per_latency_clk * math.ceil(latency_clk)))
