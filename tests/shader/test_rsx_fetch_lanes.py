"""RSX's TEX writes each texel channel it keeps in that channel's lane (its destination has a
write mask and no selects: RPCS3 RSXFragmentProgram.h ``OPDEST``), so single-channel fetches of
one channel take that lane of as many registers as are live at once (``rsx.register_space``,
``rsx.texel_lanes``), and the listing prints them there; Xenos' fetch swizzle packs them.
"""
from __future__ import annotations

import re

from gpusim.machines import load_machine
from gpusim.shader import rsx, xenos
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.shader.lang import trace_shader

PS3, X360 = load_machine("ps3"), load_machine("x360")
TEX = {"t": TextureBinding("t", get_format("A8R8G8B8"), 16, 16)}


def four_w(sh, swizzle: bool = True):
    """Four taps' w, all fetched before any is read (the review's ``fetch_sw`` case)."""
    uv = sh.interp("uv", 2)
    taps = [sh.tfetch("t", uv, offset=(k - 1.5, 0.0), filter="bilinear", swizzle="w") if swizzle
            else sh.tfetch("t", uv, offset=(k - 1.5, 0.0), filter="bilinear").w for k in range(4)]
    sh.export(0, sh.combine(taps[0] + taps[1], taps[2] * taps[3], taps[0], taps[3]))


def _tex_dests(text: str) -> list[str]:
    return re.findall(r"TEX[rh] ([rh]\d+(?:\.[xyzw]+)?),", text)


def test_rsx_single_channel_fetches_are_in_their_channels_lane():
    for swizzle in (True, False):
        t = trace_shader("s", lambda sh: four_w(sh, swizzle), TEX)
        prog = rsx.schedule(t, PS3)
        dests = _tex_dests(prog.listing())
        assert len(dests) == 4 and all(d.endswith(".w") for d in dests), dests
        order = rsx._unit_order(prog.passes)
        pos = {i: n for n, g in enumerate(order) for i in g}
        ops = {o.id: o for p in prog.passes for o in p.unit1 + p.unit2}
        fetches = [o for o in ops.values() if o.kind == "fetch"]
        spans = [(pos[f.id], max(pos[u] for u in f.users if u in pos)) for f in fetches]
        live_w = max(sum(a <= n < b or a == n for a, b in spans) for n in range(len(order)))
        assert prog.registers >= live_w >= 2  # lane w of as many registers as are live at once
        assert prog.placement.count == prog.registers
        x = xenos.schedule(t, X360)
        assert x.gprs <= 2 < prog.registers  # Xenos' fetch swizzle writes them in any lanes


def test_rsx_whole_fetch_lanes_are_unchanged():
    def whole(sh):
        uv = sh.interp("uv", 2)
        sh.export(0, sh.add(sh.tfetch("t", uv), sh.tfetch("t", sh.mul(uv, 0.5))))

    prog = rsx.schedule(trace_shader("s", whole, TEX), PS3)
    assert _tex_dests(prog.listing()) == ["r0", "r1"] and prog.registers == 2


def test_a_placement_search_of_more_values_than_its_bound_keeps_the_greedy_placement():
    """The search recurses once per value: a shader of hundreds of values (ssao's HBAO report
    shader on ps3) hit Python's recursion limit; past MAX_VALUES it is not tried."""
    from gpusim.shader import placement_search

    n = 4 * placement_search.MAX_VALUES
    items = [(i, i + 1, i, [0], False, {0: 3}) for i in range(n)]
    assert placement_search.search(items, 3, 1) is None
    few = items[:8]
    assert placement_search.search(few, 1, 1) is not None  # one at a time in one w lane


def test_the_slot_bound_refuses_only_placements_the_search_cannot_find(monkeypatch):
    """``peak_slots`` over ``SLOTS * target`` answers None without searching: on random value
    sets, every one the bound refuses is one the unbounded search finds no placement for."""
    import random

    from gpusim.shader import placement_search as ps

    rng = random.Random(5)
    cases = []
    for _ in range(400):
        items, t = [], 0
        for vid in range(rng.randint(1, 9)):
            t += rng.randint(0, 2)
            kept = sorted(rng.sample(range(4), rng.randint(1, 4)))
            pins = {kept[0]: rng.randrange(4)} if rng.random() < 0.3 else None
            items.append((t, t + rng.randint(1, 6), vid, kept, rng.random() < 0.4, pins))
        target, fp16 = rng.randint(1, 3), rng.choice((1, 2))
        if ps.peak_slots(items, fp16) > ps.SLOTS * target:
            cases.append((items, target, fp16))
    assert len(cases) > 50
    monkeypatch.setattr(ps, "peak_slots", lambda items, fp16_slots: 0)
    monkeypatch.setattr(ps, "NODE_BUDGET", 10 ** 9)
    for items, target, fp16 in cases:
        assert ps.search(items, target, fp16) is None, items


def test_a_search_asked_again_gives_the_same_placement_as_a_copy():
    """``search`` remembers its answers (one shader searched for many draws): the second answer
    equals the first, and changing one leaves the other as it was."""
    from gpusim.shader import placement_search as ps

    items = [(i, i + 2, i, [0, 1], False, {0: (i % 2) * 2}) for i in range(6)]
    first = ps.search(items, 2, 1)
    again = ps.search(items, 2, 1)
    assert first is not None and first == again and first is not again
    first[0][3]["x"] = "mutated"
    assert ps.search(items, 2, 1) == again
