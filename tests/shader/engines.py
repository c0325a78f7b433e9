"""Both evaluations of one draw's shader, compared (``tests/shader/test_compiler*.py``)."""
from __future__ import annotations

import numpy as np

from gpusim.draws import interpolants as interpolation
from gpusim.shader.compiler import run as compiled
from gpusim.shader.lang import eval_shader, trace_shader


def same(a, b) -> bool:
    """Equal arrays, NaN equal to NaN: bit for bit but for a zero's sign (numpy's own min and
    max give +0 or -0 by array length)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        a = np.broadcast_to(a, b.shape) if a.size and a.ndim == b.ndim else a
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def differences(draw, alu_fp16=False, width=None, height=None, texels=None, interps=None) -> list[str]:
    """What differs between the interpreter's and the compiled kernel's evaluation of ``draw``
    (its texels, size or interpolants replaced where given); [] when nothing does. Raises
    when the shader does not compile."""
    w = draw.coverage.width if width is None else width
    h = draw.coverage.height if height is None else height
    tx = draw.texels if texels is None else texels
    ip = interpolation.per_pixel(draw) if interps is None else interps
    prog = compiled.program(draw.name, draw.shader, draw.textures, **draw.params)
    assert prog is not None, f"{draw.name}: not compiled"
    out = []
    if prog.trace != trace_shader(draw.name, draw.shader, draw.textures, **draw.params):
        out.append("trace")
    got = compiled.evaluate(prog, draw.textures, tx, w, h, draw.viewport, alu_fp16=alu_fp16, interps=ip,
                           min_work=0)
    assert got is not None, f"{draw.name}: inputs not compiled"
    ref = eval_shader(draw.name, draw.shader, draw.textures, tx, w, h, draw.viewport,
                      alu_fp16=alu_fp16, interps=ip, **draw.params)
    if sorted(ref.outputs) != sorted(got.outputs):
        out.append(f"targets {sorted(ref.outputs)} vs {sorted(got.outputs)}")
    for t in ref.outputs:
        if t in got.outputs and not same(ref.outputs[t], got.outputs[t]):
            out.append(f"export {t}")
    if len(ref.fetch_coords) != len(got.fetch_coords):
        out.append(f"{len(ref.fetch_coords)} fetch entries vs {len(got.fetch_coords)}")
    for e, (r, g) in enumerate(zip(ref.fetch_coords, got.fetch_coords)):
        if not (same(r[0], g[0]) and same(r[1], g[1])):
            out.append(f"fetch entry {e}")
    for name, a, b in (("a0", ref.a0_indices, got.a0_indices), ("branch", ref.branch_masks, got.branch_masks)):
        if sorted(a) != sorted(b):
            out.append(f"{name} keys {sorted(a)} vs {sorted(b)}")
            continue
        for k in a:
            if len(a[k]) != len(b[k]) or not all(same(x, y) for x, y in zip(a[k], b[k])):
                out.append(f"{name} {k}")
    if ref.fetch_coarse:
        out.append("coarse entries")
    return out
