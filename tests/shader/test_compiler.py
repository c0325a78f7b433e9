"""The shader compiler against the interpreter: every construct of the shader API, compiled into
a kernel and run, gives the interpreter's exports, fetch coordinates, a0 indices and branch
masks bit for bit (a zero's sign aside: numpy's own min and max give either), on ordinary,
odd-sized and hostile inputs (NaN, infinities, huge values, denormals); the recorded DAG is
``TraceBackend``'s; the scalar ops and the fp16 rounding are numpy's."""
from __future__ import annotations

import numpy as np
import pytest

from gpusim.shader import alu
from gpusim.shader.compiler import run as compiled
from gpusim.shader.compiler import scalar_ops as so
from gpusim.shader.formats import FORMATS
from gpusim.shader.ir import TextureBinding
from gpusim.shader.jit import njit
from gpusim.shader.lang import eval_shader, trace_shader

from engines import same


@pytest.fixture(autouse=True)
def _compiled_engine(monkeypatch):
    monkeypatch.setenv(compiled.ENGINE_ENV, "compiled")


def _hostile(shape, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-2, 2, shape).astype(np.float32)
    flat = a.reshape(-1)
    picks = rng.choice(flat.size, size=min(flat.size, 60), replace=False)
    specials = np.array([np.nan, np.inf, -np.inf, 3e38, -3e38, 1e-42, -0.0, 0.0, 65519.0, 1e-8],
                        np.float32)
    flat[picks] = specials[np.arange(picks.size) % specials.size]
    return a


def _compare(name, shader, textures, texels, w, h, alu_fp16=False, interps=None, **params):
    prog = compiled.program(name, shader, textures, **params)
    assert prog is not None, "not compiled"
    assert prog.trace == trace_shader(name, shader, textures, **params)
    got = compiled.evaluate(prog, textures, texels, w, h, alu_fp16=alu_fp16, interps=interps, min_work=0)
    assert got is not None, "inputs not compiled"
    with np.errstate(all="ignore"):
        ref = eval_shader(name, shader, textures, texels, w, h, alu_fp16=alu_fp16, interps=interps,
                          **params)
    assert sorted(ref.outputs) == sorted(got.outputs)
    for t in ref.outputs:
        assert same(np.broadcast_to(ref.outputs[t], got.outputs[t].shape), got.outputs[t]), f"export {t}"
    assert len(ref.fetch_coords) == len(got.fetch_coords)
    for e, (r, g) in enumerate(zip(ref.fetch_coords, got.fetch_coords)):
        assert same(r[0], g[0]) and same(r[1], g[1]), f"fetch entry {e}"
    for a, b in ((ref.a0_indices, got.a0_indices), (ref.branch_masks, got.branch_masks)):
        assert sorted(a) == sorted(b)
        for k in a:
            assert len(a[k]) == len(b[k]) and all(same(x, y) for x, y in zip(a[k], b[k]))
    return got


def _binding(name, fmt, w, h):
    return TextureBinding(name, FORMATS[fmt], w, h)


def alu_shader(sh, k: float):
    uv = sh.interp("uv", 2)
    t = sh.tfetch("src", uv, filter="bilinear")
    a = sh.mad(t, sh.const([k, 2.0, -1.0, 0.5]), t.wzyx)
    b = sh.combine(sh.dp3(a, t), sh.dp4(a, a), sh.dp2(a.xy, t.zw), sh.frc(a.x))
    c = sh.add(sh.rcp(a.x), sh.rsq(b.y)) * sh.log(sh.abs(b.z))
    d = sh.sat(sh.exp(c)) + sh.min(a, b) - sh.max(b, t)
    e = sh.cmp(a - 0.25, b, d) + sh.select(sh.lt(a, b), t, d)
    f = sh.combine(sh.nrm(e.xyz), sh.div(e.w, a.y))
    g = sh.combine(sh.nrm(f.xy), sh.le(f.z, 0.1), sh.ne(f.w, f.w))
    h = sh.scale(g, 4.0) + sh.scale(-f, 0.125) + sh.ge(f, g) + sh.eq(f, g) + sh.gt(g, f)
    sh.export(0, h)
    sh.export(1, sh.clamp(f.x, -0.5, 0.5))


def test_every_alu_op_on_hostile_texels():
    tex = {"src": _binding("src", "A16B16G16R16F", 29, 17)}
    _compare("alu", alu_shader, tex, {"src": _hostile((17, 29, 4))}, 31, 13, k=3.0)


def fetch_shader(sh):
    uv = sh.interp("uv", 2)
    acc = sh.const([0.0, 0.0, 0.0, 0.0])
    for k, (filt, addr) in enumerate([("point", "clamp"), ("bilinear", "wrap"), ("bilinear", "border"),
                                      ("point", "wrap"), ("point", "border"), ("trilinear", "clamp")]):
        t = sh.tfetch("src", uv * (1.0 + 0.7 * k) - 0.3, offset=(k - 2.5, 1.5 - k), filter=filt,
                      address=addr, signed=k % 2 == 1, exp_bias=k - 2,
                      border=(1.0, 1.0, 1.0, 1.0) if addr == "border" else (0.0, 0.0, 0.0, 0.0))
        acc = acc + t
    acc = acc + sh.tfetch("small", uv, filter="bilinear", swizzle="x1y0")
    sh.export(0, acc)
    sh.export(1, sh.shadow_pcf("depth", uv * 1.3 - 0.1, uv.x, offset=(0.5, -0.5)))


@pytest.mark.parametrize("size", [(40, 24), (1, 1), (7, 3), (0, 5)])
def test_every_fetch_state_at_odd_sizes(size):
    tex = {"src": _binding("src", "A8R8G8B8", 13, 11), "small": _binding("small", "G16R16F", 5, 3),
           "depth": _binding("depth", "D24S8", 16, 8)}
    rng = np.random.default_rng(1)
    texels = {"src": rng.random((11, 13, 4), dtype=np.float32), "small": _hostile((3, 5, 2), 2),
              "depth": rng.random((8, 16, 1), dtype=np.float32)}
    _compare("fetch", fetch_shader, tex, texels, *size)


def test_hostile_coordinates():
    tex = {"src": _binding("src", "A8R8G8B8", 13, 11), "small": _binding("small", "G16R16F", 5, 3),
           "depth": _binding("depth", "D24S8", 16, 8)}
    rng = np.random.default_rng(3)
    texels = {"src": rng.random((11, 13, 4), dtype=np.float32), "small": rng.random((3, 5, 2), dtype=np.float32),
              "depth": rng.random((8, 16, 1), dtype=np.float32)}
    uv = _hostile((9, 23, 2), 4) * np.float32(3.0)
    _compare("fetch", fetch_shader, tex, texels, 23, 9, interps={"uv": uv})


def loop_shader(sh, count: int, bound: str):
    uv = sh.interp("uv", 2)
    table = sh.consts("table", np.linspace(-1, 1, 24, dtype=np.float32).reshape(6, 4))

    def outer(i, carried):
        acc, w = carried

        def inner(j, c2):
            t = sh.tfetch("src", c2.xy, offset=(1.0, -1.0), filter="bilinear")
            return c2 * 0.5 + t * table[j + 1]
        acc = sh.loop(2, inner, acc)
        a0 = sh.mova(sh.mul(acc.x, 3.0))
        hit = sh.branch(acc.y - 0.2, lambda: acc * table[a0 + 1], lambda: w)
        return hit + table[i] if bound == "aL" else hit + i, w
    out, _ = sh.loop(count, outer, (sh.combine(uv, uv), sh.const([0.5, 0.25, 0.0, 1.0])), start=1,
                     bound=bound)
    sh.export(0, out)


@pytest.mark.parametrize("count,bound", [(3, "aL"), (0, "aL"), (4, "uniform")])
def test_loops_branches_and_address_register(count, bound):
    tex = {"src": _binding("src", "A8R8G8B8", 8, 8)}
    texels = {"src": _hostile((8, 8, 4), 5)}
    got = _compare("loops", loop_shader, tex, texels, 15, 9, count=count, bound=bound)
    assert bool(got.a0_indices) == (count > 0)


def array_shader(sh, rows: int):
    """A constant array of ``rows`` registers read in a loop (aL), through a0 and statically,
    and a constant allocated after it."""
    uv = sh.interp("uv", 2)
    table = sh.consts("table", np.linspace(-1, 1, 4 * rows, dtype=np.float32).reshape(rows, 4))
    after = sh.const([0.5, -0.25, 2.0, 1.0])

    def body(i, acc):
        return sh.mad(acc, table[i], table[sh.mova(acc.x * 5.0) + 1])
    out = sh.loop(rows, body, sh.combine(uv, uv))
    sh.export(0, out * after + table[2])


def test_a_constant_array_of_another_length_shares_the_kernel():
    """The registers of constant reads are the kernel's arguments (``CR``), not its text: a light
    array of another length (every tile's light count) compiles once, and each evaluates bit for
    bit."""
    tex = {"src": _binding("src", "A8R8G8B8", 4, 4)}
    sources = set()
    for rows in (3, 4, 9):
        prog = compiled.program("arrays", array_shader, tex, rows=rows)
        sources.add(compiled.kernel_source(prog, False)[0])
        _compare("arrays", array_shader, tex, {"src": _hostile((4, 4, 4), rows)}, 11, 7, rows=rows)
    assert len(sources) == 1


def half_shader(sh):
    uv = sh.interp("uv", 2)
    t = sh.tfetch("src", uv, filter="bilinear")
    with sh.fp16():
        a = sh.mad(t, 300.0, -0.001)
        b = sh.rcp(a) * 70000.0
    sh.export(0, sh.half(a + b))


@pytest.mark.parametrize("fp16", [False, True])
def test_fp16_registers(fp16):
    tex = {"src": _binding("src", "A16B16G16R16F", 9, 7)}
    _compare("half", half_shader, tex, {"src": _hostile((7, 9, 4), 6) * np.float32(300)}, 11, 6,
             alu_fp16=fp16)


@njit
def _halves(x, out):
    scratch = np.empty(1, np.float32)
    bits = scratch.view(np.uint32)
    for i in range(x.shape[0]):
        out[i] = so.to_half(x[i], scratch, bits)


def test_half_rounding_is_numpys():
    """Every 256th float32 bit pattern, and the neighbours of every fp16 boundary."""
    pats = np.arange(0, 2 ** 32, 256, dtype=np.uint64).astype(np.uint32)
    halves = np.arange(2 ** 16, dtype=np.uint16).view(np.float16).astype(np.float32).view(np.uint32)
    near = (halves[:, None].astype(np.int64) + np.arange(-3, 4)[None, :]).reshape(-1) % 2 ** 32
    mid = (halves.astype(np.int64) + 0x1000).astype(np.uint32)  # ties at fp16 precision
    x = np.concatenate([pats, near.astype(np.uint32), mid]).view(np.float32)
    out = np.empty_like(x)
    _halves(x, out)
    assert same(alu.to_half(x), out)


@njit(error_model="numpy")
def _unary(code, x, out):
    for i in range(x.shape[0]):
        a = x[i]
        out[i] = (so.f_rcp(a) if code == 0 else so.f_rsq(a) if code == 1 else so.f_log(a) if code == 2
                  else so.f_exp(a) if code == 3 else so.f_frc(a) if code == 4 else so.f_sat(a)
                  if code == 5 else so.f_mova(a))


@pytest.mark.parametrize("code,op", enumerate(["rcp", "rsq", "log", "exp", "frc", "sat", "mova"]))
def test_scalar_ops_are_the_alus(code, op):
    x = _hostile((200_000,), code) * np.float32(10.0 ** (code - 2))
    out = np.empty_like(x)
    _unary(code, x, out)
    with np.errstate(all="ignore"):
        assert same(alu.ALU_EVAL[op](x), out)


def test_unsupported_constructs_fall_back():
    """A mip-mapped texture is the interpreter's: ``program`` records it, ``evaluate`` declines."""
    def mipped(sh):
        sh.export(0, sh.tfetch("m", sh.interp("uv", 2), filter="trilinear"))
    b = {"m": TextureBinding("m", FORMATS["A8R8G8B8"], 8, 8, levels=3)}
    prog = compiled.program("m", mipped, b)
    assert prog is not None
    assert compiled.evaluate(prog, b, {"m": np.zeros((8, 8, 4), np.float32)}, 4, 4, min_work=0) is None


def test_engine_env_chooses_and_refuses(monkeypatch):
    from gpusim.errors import GpusimError
    monkeypatch.setenv(compiled.ENGINE_ENV, "interpreter")
    assert compiled.program("alu", alu_shader, {"src": _binding("src", "A8R8G8B8", 4, 4)}, k=1.0) is None
    monkeypatch.setenv(compiled.ENGINE_ENV, "fast")
    with pytest.raises(GpusimError, match="not a shader engine"):
        compiled.engine()


def test_a_kernels_key_holds_the_modules_it_calls(monkeypatch):
    """numba's cache sees a function's own file only: a change in the samplers or scalar ops a
    kernel calls must give the kernel another key (another file, compiled afresh)."""
    from gpusim.shader.compiler import cache

    before = cache._key("def kernel(): pass")
    monkeypatch.setattr(cache, "runtime_digest", lambda: "another version of the samplers")
    assert cache._key("def kernel(): pass") != before
    assert set(cache.RUNTIME_MODULES) >= {"gpusim.shader.sample", "gpusim.shader.compiler.samplers",
                                          "gpusim.shader.compiler.scalar_ops"}

