"""Cost a declared frame graph on a machine at a fidelity level: the frame's passes, what was
left out and what that saved, the listings, and the CPU/GPU timeline.

The graph (``gpusim.graph.frame_graph``) says which nodes are live and which targets are resolved; this
module asks the costing (``gpusim.cost.pipeline``) for each live GPU node's steps and each left-out
node's saving, and hands the costed nodes to ``gpusim.graph.frame_timeline``. A pass that counts a
query writes its report (``gpusim.graph.query.report_step``); a pass predicated on a query tested by
the GPU first waits for the queried draw to drain (``gpusim.graph.query.wait_step``), whether it is
then issued or left out; a later pass predicated on the same query finds the result known. Costs reach an optional
``listener`` (``on_draw``) as they are computed.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from gpusim.cost import batches, costing as cost, pipeline
from gpusim.draws import evaluation
from gpusim.graph import query
from gpusim.graph.frame_graph import GPU, UNNEEDED, Derived, FrameGraph, Node, Skip
from gpusim.graph.frame_timeline import frame_timelines
from gpusim.records.frame import FrameResult, LeftOut, PassCost
from gpusim.machines import Machine


def _draw_pass(machine: Machine, node: Node, level: str, listener, rejected: bool) -> PassCost:
    """A node's draw: as issued (``rejected``: only what its rejection lets through) or whole."""
    ep, mask = node.evaluated, (node.reject.mask if (rejected and node.reject) else None)
    if node.tile_px:
        return pipeline.cost_tiled_pass(machine, ep, node.tile_px, level, mask, listener=listener)
    if mask is not None:  # a Hi-stencil rejection: the draw meets it on every tile it covers
        ep = pipeline.restrict(ep, mask, (int(machine["hiz_tile_w_px"]), int(machine["hiz_tile_h_px"])))
    return PassCost(ep.name, (cost.cost_draw(machine, ep.run, level, listener=listener),))


def _resolve_steps(machine: Machine, node: Node, resources, level: str, listener) -> list:
    out = []
    for r in resources:
        i = node.writes.index(r.name)
        name = f"{node.name}_resolve" + (f"_{r.name}" if i else "")
        out.append(cost.cost_resolve(machine, name, r.width, r.height, r.format, r.format, level,
                                     listener=listener))
    return out


def node_passes(machine: Machine, node: Node, resolves, level: str, listener=None) -> list[PassCost]:
    """The passes a GPU node issues, its resolves after its last draw."""
    if node.cost is not None:
        passes = list(node.cost(machine, level, listener))
    elif node.batched:
        passes = batches.cost_draw_batches(machine, list(node.batched), level, listener)
    elif node.draws:
        passes = [PassCost(ep.name, (cost.cost_draw(machine, ep.run, level, listener=listener),))
                  for ep in node.draws]
    elif node.evaluated is not None:
        passes = [_draw_pass(machine, node, level, listener, rejected=True)]
    else:
        passes = []
    steps = _resolve_steps(machine, node, resolves, level, listener)
    if not steps:
        return passes
    if not passes:
        return [PassCost(node.name, tuple(steps))]
    last = passes[-1]
    return passes[:-1] + [PassCost(last.name, last.steps + tuple(steps))]


def _clk(passes: list[PassCost]) -> int:
    return sum(p.total_clk for p in passes)


@dataclass
class ExecutedGraph:
    """A graph costed on one machine: the live GPU nodes' passes in order, the left-out records,
    the listings of the live shaders and the derivation they came from."""

    passes: list[PassCost]
    by_node: dict[str, list[PassCost]]
    left_out: list[LeftOut]
    listings: dict[str, str]
    derived: Derived
    waits: dict[str, PassCost] = field(default_factory=dict)  # predicated node -> its wait


def execute(graph: FrameGraph, machine: Machine, level: str, listener=None) -> ExecutedGraph:
    """Cost the live nodes of ``graph`` and record what was left out, in declaration order:
    unneeded nodes (one record per reason), rejected tiles or pixels (one per rejection label,
    summed over the nodes that share it), then the technique's declared skips."""
    edram = machine.has_edram
    derived = graph.derive(edram, predicated_off=graph.predicated_off(machine) if graph.queries else None)
    live = {n.name for n in derived.live}
    by_node: dict[str, list[PassCost]] = {}
    waits: dict[str, PassCost] = {}
    tested: set[str] = set()
    listings: dict[str, str] = {}
    entries: dict[tuple[str, str], list] = {}  # (what-key, why) -> [what, saved clk]
    order: list[tuple[str, str]] = []

    def note(key, what, why, clk):
        k = (key, why)
        if k not in entries:
            entries[k] = [what, 0]
            order.append(k)
        elif key.startswith("culled:"):
            entries[k][0] += f", {what}"
        entries[k][1] += clk

    for node in graph.nodes:
        if node.kind != GPU:
            continue
        if node.predicate and node.predicate_side == query.GPU_SIDE and node.predicate not in tested and (
                node.name in live or node.name in derived.predicated):
            tested.add(node.predicate)  # a later pass predicated on it finds the result known
            q = graph.queries[node.predicate][1]
            waits[node.name] = PassCost(f"{node.name}_predicate",
                                        (query.wait_step(machine, q, level, node.name),))
        if node.name in live:
            passes = node_passes(machine, node, derived.resolves.get(node.name, ()), level, listener)
            passes = _with_report(machine, graph, node, passes, level)
            by_node[node.name] = passes
            if evaluation.listings():
                for name, run in node.listing_runs.items():
                    listings[name] = cost.program(run, machine).listing()
            if node.reject is not None and node.evaluated is not None:
                whole = _draw_pass(machine, node, level, listener, rejected=False)
                shaded = sum(p.total_clk for p in passes) - sum(
                    s.total_clk for p in passes for s in p.steps if s.kind == "resolve")
                note("reject:" + node.reject.what, node.reject.what, node.reject.why,
                     whole.total_clk - shaded)
        else:
            resolves = derived.resolved_on_culled(node) if edram else ()
            saved = _clk(node_passes(machine, node, resolves, level, listener))
            why = derived.predicated.get(node.name) or node.skip_why or (graph.why_no_output if not graph.outputs and node.why_unneeded
                                    == UNNEEDED else node.why_unneeded)
            note("culled:", node.left_out_as or node.name, why, saved)
    for sk in graph.skips:
        note("skip:" + sk.what, sk.what, sk.why, _skip_clk(machine, sk, level, listener))
    left_out = [LeftOut(entries[k][0], k[1], machine.clk_to_ms(entries[k][1])) for k in order]
    passes = [p for n in graph.nodes for p in ([waits[n.name]] if n.name in waits else [])
              + by_node.get(n.name, [])]
    return ExecutedGraph(passes, by_node, left_out, listings, derived, waits)


def _skip_clk(machine: Machine, sk: Skip, level: str, listener) -> int:
    """What a declared skip saved: its own estimate, or ``times`` the cheapest of the draws it
    would have issued, or nothing."""
    if sk.saved_clk is not None:
        return int(sk.saved_clk(machine, level, listener))
    if sk.saved_draws:
        return int(sk.times * min(cost.cost_draw(machine, run, level, listener=listener).total_clk
                                  for run in sk.saved_draws))
    return 0


def _with_report(machine: Machine, graph: FrameGraph, node: Node, passes: list[PassCost],
                 level: str) -> list[PassCost]:
    """A querying node's passes with its report written after its last step, where the
    machine writes one for the way its query is tested."""
    if node.query is None:
        return passes
    sides = {n.predicate_side for n in graph.nodes if n.predicate == node.query.name} or {query.GPU_SIDE}
    step = query.report_step(machine, node.query, level,
                             query.CPU_SIDE if query.CPU_SIDE in sides else query.GPU_SIDE)
    if step is None:
        return passes
    if not passes:
        return [PassCost(node.name, (step,))]
    return passes[:-1] + [PassCost(passes[-1].name, passes[-1].steps + (step,))]


def run_graph(graph: FrameGraph, machine: Machine, level: str, params: dict, images: dict,
              listener=None, timeline: bool = True, notes: dict | None = None) -> FrameResult:
    """The frame of a declared graph: its costed passes, left-out work, listings, images and,
    when ``timeline``, the CPU/GPU timelines derived from the graph."""
    ex = execute(graph, machine, level, listener)
    notes = dict(notes or {})
    if graph.queries:
        notes.setdefault("queries", query_notes(graph, ex))
    frame = FrameResult(graph.technique, machine, level, params, ex.passes, ex.left_out,
                        dict(images), ex.listings, {}, notes)
    if timeline and ex.passes:
        frame.timelines.update(frame_timelines(graph, ex, machine))
    return frame


def query_notes(graph: FrameGraph, ex: ExecutedGraph) -> dict:
    """JSON-ready: each query's counts and the pass counting it, and what became of each pass
    predicated on it ("issued", or why it was not)."""
    live = {n.name for n in ex.derived.live}
    out = {}
    for name, (counting, q) in graph.queries.items():
        preds = {n.name: ("issued" if n.name in live else ex.derived.predicated.get(n.name, "unneeded"))
                 for n in graph.nodes if n.predicate == name}
        out[name] = {"counted_by": counting, "draw": q.draw, "passed_px": q.passed_px,
                     "coarse_px": q.coarse_px, "samples": q.samples, "predicated": preds}
    return out
