"""A placement of values in at most ``target`` registers by depth-first search, for
``allocation`` where some values' lanes are fixed (RSX's TEX writes each texel channel in its own
lane, ``fetch_swizzle``): greedy first-fit packs such values worse than free ones, so the listing
would use more registers than the program's register space says. The search tries each value's
registers, halves and lanes in turn, in issue order, up to ``NODE_BUDGET`` steps; None when it
finds none in that many (the caller keeps its greedy placement), or at once when the values live
together at some issue need more register slots than ``target`` registers have (``peak_slots``):
then no placement exists, and the search would only spend its budget finding none. An answer is
remembered (``KEPT_SEARCHES``): the same values search once however many draws schedule them.
"""
from __future__ import annotations

import copy
from itertools import combinations

SLOTS = 8
NODE_BUDGET = 20000
"""Search steps at most: a placement of a shader's few dozen values is found in far fewer."""
MAX_VALUES = 256
"""Values at most for a search (its depth is one level per value): a longer shader, an unrolled
loop of hundreds, keeps its greedy placement."""
KEPT_SEARCHES = 4096
"""Searches remembered (``search`` is a function of its arguments): one shader scheduled for many
draws (a tile's light batches, a sweep's points) searches once; past this many, forgotten."""

_DONE: dict = {}


class _GiveUp(Exception):
    pass


def search(items: list[tuple], target: int, fp16_slots: int) -> dict | None:
    """``items``: (start, end, value id, kept components, half, pins {component: lane} or None)
    in issue order; returns value id -> (register, fp16 slots taken, file, {component: lane}),
    or None."""
    if len(items) > MAX_VALUES or peak_slots(items, fp16_slots) > SLOTS * target:
        return None
    key = (tuple((a, b, vid, tuple(kept), half, None if pins is None else tuple(sorted(pins.items())))
                 for a, b, vid, kept, half, pins in items), target, fp16_slots, NODE_BUDGET)
    if key not in _DONE:
        if len(_DONE) >= KEPT_SEARCHES:
            _DONE.clear()
        _DONE[key] = _search(items, target, fp16_slots)
    return copy.deepcopy(_DONE[key])


def _search(items: list[tuple], target: int, fp16_slots: int) -> dict | None:
    """``search`` itself: the depth-first search, up to ``NODE_BUDGET`` steps."""
    regs: list[list[int | None]] = []  # per register: the end of the value in each slot
    choice: dict = {}
    steps = [0]

    def dfs(i: int) -> bool:
        if i == len(items):
            return True
        steps[0] += 1
        if steps[0] > NODE_BUDGET:
            raise _GiveUp
        start, end, vid, kept, half, pins = items[i]
        order = sorted(range(len(regs)), key=lambda k: -sum(_busy(regs[k], start)))
        for k in order + ([len(regs)] if len(regs) < target else []):
            new = k == len(regs)
            if new:
                regs.append([None] * SLOTS)
            for taken, file, at in _options(regs[k], start, kept, half, pins, fp16_slots):
                saved = [regs[k][x] for x in taken]
                for x in taken:
                    regs[k][x] = end
                choice[vid] = (k, taken, file, at)
                if dfs(i + 1):
                    return True
                for x, v in zip(taken, saved):
                    regs[k][x] = v
            if new:
                regs.pop()
        return False

    try:
        return choice if dfs(0) else None
    except _GiveUp:
        return None


def _in_a_half(half: bool, fp16_slots: int) -> bool:
    """Whether a value takes one half of a register (an fp16 value where a register holds two:
    a slot per component), else both halves (two slots per component)."""
    return half and fp16_slots == 1


def peak_slots(items: list[tuple], fp16_slots: int) -> int:
    """The most slots the values live at any value's issue take together (a value is live at
    another's start while its end is later, as ``_busy`` counts a slot taken): a lower bound on
    what any placement needs."""
    live: list[tuple[int, int]] = []
    peak = 0
    for start, end, _, kept, half, _ in items:
        live = [(e, n) for e, n in live if e > start]
        live.append((end, len(kept) * (1 if _in_a_half(half, fp16_slots) else 2)))
        peak = max(peak, sum(n for _, n in live))
    return peak


def _busy(slots: list, start: int) -> list[bool]:
    return [v is not None and v > start for v in slots]


def _options(slots: list, start: int, kept: list[int], half: bool, pins: dict | None,
             fp16_slots: int):
    """(slots taken, file, {component: lane}) for each way the value fits in the register."""
    busy = _busy(slots, start)
    halves = (0, 1) if _in_a_half(half, fp16_slots) else (None,)
    pins = pins or {}
    rest = [c for c in kept if c not in pins]
    for h in halves:
        def cells(c: int) -> list[int]:
            return [4 * h + c] if h is not None else [2 * c, 2 * c + 1]
        free = [c for c in range(4) if not any(busy[x] for x in cells(c))]
        needed = sorted(set(pins.values()))
        if not set(needed) <= set(free):
            continue
        spare = [c for c in free if c not in needed]
        for lanes in combinations(spare, len(rest)):
            at = {c: "xyzw"[ln] for c, ln in pins.items()}
            at.update({c: "xyzw"[ln] for c, ln in zip(rest, lanes)})
            used = sorted({"xyzw".index(v) for v in at.values()})
            yield [x for c in used for x in cells(c)], "h" if h is not None else "r", at
