"""The eval interpretation of the shader API: ``EvalBackend`` runs a shader on float32 arrays
over the pixels of a draw and computes its image (the exports), recording what the cost model
reads off the pixels: every fetch's texel coordinates, the a0 registers each pixel read, and the
pixels taking each dynamic branch. The ALU ops' arithmetic is ``alu``'s; the texture unit's is
``sample``'s.
"""
from __future__ import annotations

import weakref
from typing import Callable

import numpy as np

from gpusim.errors import GpusimError
from gpusim.shader import evalops, mips
from gpusim.shader.alu import (ALU_EVAL, ARITH, ONE_COMP, pick, register_dtype, to_half,
                               uniform_lead, uniform_map)
from gpusim.shader.backend import (LANES, AddressIndex, Backend, ConstArray, LoopIndex, Val,
                                   check_bound, check_interp, clamp_index,
                                   result_comps)
from gpusim.shader.sample import fetch, pcf, sample, sample_border, texel_coords
from gpusim.shader.fetch_swizzle import check_swizzle, swizzled
from gpusim.shader.sampler import check_fetch
from gpusim.shader.widths import check_widths

_NEGATIONS_KEPT = 8
"""How many of the latest negations ``EvalBackend`` keeps (a loop negates its invariants on
every trip)."""


class EvalBackend(Backend):
    """Computes the image: every value is a float32 array of shape (height, width, comps).

    ``alu_fp16``: the machine's fragment ALUs have fp16 registers (``Machine.has_fp16_alu``),
    so a ``half`` value (``sh.half``, ``sh.fp16()``) is computed at fp32 and stored rounded to
    float16, as an RSX op writing an ``h`` register does; without (Xenos, and the default) it is
    an fp32 value like any other. Only the image depends on it, never the trace."""

    def __init__(self, name, textures, texels: dict[str, np.ndarray], width: int, height: int,
                 viewport: tuple[int, int, int, int] | None = None, uv: np.ndarray | None = None,
                 const_rows: np.ndarray | None = None, alu_fp16: bool = False,
                 interps: dict[str, np.ndarray] | None = None):
        """``uv`` ((height, width, 2) float32), when given, is each pixel's own interpolant in
        place of the viewport's grid, and ``const_rows`` ((height, width) int) each pixel's row
        of a batched constant array (``consts`` with a leading per-draw axis): together they
        evaluate many draws of one shader that differ in their rectangle and constants as one
        (the draws' pixels packed side by side), each pixel computing what its own draw would.
        ``interps``: the draw's named interpolants, each pixel's value ((height, width, comps)
        float32, ``gpusim.draws.interpolants.per_pixel``); one named ``uv`` replaces the
        default."""
        super().__init__(name, textures)
        self.alu_fp16 = bool(alu_fp16)
        self.texels = texels
        self.width, self.height = width, height
        self.viewport = viewport or (0, 0, width, height)
        self.pixel_uv = uv
        self.interps = dict(interps or {})
        self.const_rows = const_rows
        self.outputs: dict[int, np.ndarray] = {}
        self.fetch_coords: list[tuple[np.ndarray, np.ndarray]] = []
        self.fetch_coarse: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # trilinear entries' coarser level
        self._coords: dict[tuple, tuple] = {}  # (id(uv), size, offset, address) -> (ref to uv, (u, v))
        self.a0_indices: dict[int, list[np.ndarray]] = {}  # read id -> register per pixel, per run
        # (of ``register_dtype``: int8 for the light shaders' arrays)
        self.branch_masks: dict[int, list[np.ndarray]] = {}  # branch id -> pixels taking ``then``, per run
        self._quiet = False  # numpy's floating-point warnings already off (``run``)
        self._literals: dict[bytes, Val] = {}
        self._negations: dict[int, tuple[Val, Val]] = {}
        self._chains: dict[str, list[np.ndarray]] = {}  # a mip-mapped texture's levels

    def run(self, shader: Callable, **params) -> "EvalBackend":
        """``shader(self, **params)`` with numpy's floating-point warnings off once for the
        whole program (the ALUs saturate; the warnings are not errors) rather than per op."""
        with np.errstate(all="ignore"):
            self._quiet = True
            try:
                shader(self, **params)
            finally:
                self._quiet = False
                # the run's values refer back to this backend: dropped here, a finished
                # evaluation is freed when its run is, not at the next full garbage collection
                self._literals.clear()
                self._negations.clear()
                self._coords.clear()
        return self

    def _declare_const(self, name, reg, size):
        pass

    def _uv(self) -> np.ndarray:
        """Pixel centres in the screen's [0, 1] range: a draw over a ``viewport`` rectangle
        (x0, y0, screen width, screen height) sees the screen's coordinates, as a quad over one
        tile does. Given per-pixel ``uv`` (batched draws), those."""
        if self.pixel_uv is not None:
            return self.pixel_uv
        x0, y0, sw, sh = self.viewport
        x = (np.arange(self.width, dtype=np.float32) + np.float32(x0 + 0.5)) / np.float32(max(sw, 1))
        y = (np.arange(self.height, dtype=np.float32) + np.float32(y0 + 0.5)) / np.float32(max(sh, 1))
        uv = np.empty((self.height, self.width, 2), np.float32)
        uv[..., 0] = x[None, :]
        uv[..., 1] = y[:, None]
        return uv

    def interp(self, name, comps):
        """The draw's value of interpolant ``name`` at each pixel centre; ``uv`` (2 comps) is
        the screen position unless the draw gives its own. One the draw does not provide, or
        provides with other comps, is refused naming what it provides."""
        check_interp(self.name, name, comps)
        given = self.interps.get(name)
        if given is not None and given.shape[-1] == comps:
            return Val(self, given, comps)
        if given is None and name == "uv" and comps == 2:
            return Val(self, self._uv(), 2)
        provides = {"uv": 2, **{k: v.shape[-1] for k, v in self.interps.items()}}
        listed = ", ".join(f"{k!r} ({n} comps)" for k, n in provides.items())
        raise GpusimError(f"shader {self.name}: interpolant {name!r} ({comps} comps) is not one "
                          f"the draw provides; it provides {listed}")

    def swizzle(self, v, swz):
        n = v.data.shape[-1]
        idx = [min(LANES.index(c), n - 1) for c in swz]
        return Val(self, pick(v.data, idx), len(swz))

    def const(self, value, name=None):
        """As ``Backend.const`` (the register still allocated), one value per literal: the
        shader's repeated literals (``1.0`` every loop trip) are not rebuilt each time."""
        v = np.atleast_1d(np.asarray(value, dtype=np.float32))
        if name is not None or v.ndim != 1:
            return super().const(value, name)
        key = v.tobytes()
        hit = self._literals.get(key)
        if hit is None:
            hit = self._literals[key] = super().const(value)
        else:
            self._next_const += 1
        return hit

    def _negate(self, v):
        """``-v``; the last few negations are kept, as a loop negates its invariant values
        (``c - P``) on every trip."""
        hit = self._negations.get(id(v))
        if hit is not None and hit[0] is v:
            return hit[1]
        out = Val(self, uniform_map(np.negative, v.data), v.comps)
        if len(self._negations) >= _NEGATIONS_KEPT:
            del self._negations[next(iter(self._negations))]
        self._negations[id(v)] = (v, out)
        return out

    def _combine(self, vals):
        shape = (self.height, self.width)
        parts = [np.broadcast_to(v.data, shape + (v.comps,)) for v in vals]
        return Val(self, np.concatenate(parts, axis=-1).astype(np.float32), sum(v.comps for v in vals))

    def _stored(self, out: np.ndarray) -> np.ndarray:
        """A result as its destination register holds it: float16 inside ``sh.fp16()`` on a
        machine with fp16 ALUs, else as computed."""
        return to_half(out) if self._fp16 and self.alu_fp16 else out

    def _alu(self, opcode, *srcs):
        check_widths(self.name, opcode, srcs)
        if opcode == "half" and not self.alu_fp16:  # fp32 on this machine: the value itself
            opcode = "mov"
        a = [s.data for s in srcs]
        lead = uniform_lead(a)
        if lead is not None:  # every operand is one value per component: compute it once
            a = [x[(slice(0, 1),) * len(lead)] for x in a]
        arith = ARITH.get(opcode)
        if self._quiet:
            out = evalops.arith(arith, *a) if arith is not None else None
            if out is None:
                out = ALU_EVAL[opcode](*a)
        else:  # floating-point warnings are the ALU's saturation, not errors
            with np.errstate(all="ignore"):
                out = ALU_EVAL[opcode](*a)
            if out.dtype != np.float32:
                out = out.astype(np.float32)
        if out.ndim == 2:
            out = out[..., None]
        comps = result_comps(opcode, srcs)
        if opcode in ONE_COMP:
            out = out[..., :1]
        out = self._stored(out)
        if lead is not None:
            out = np.broadcast_to(out, lead + out.shape[-1:])
        return Val(self, out, comps)

    def _scale(self, v, factor):
        out = uniform_map(lambda a: a * np.float32(factor), v.data)
        return Val(self, self._stored(out), v.comps)

    def tfetch(self, tex, uv, offset=(0.0, 0.0), filter="point", address="clamp", signed=False,
               *, lod_bias=0.0, lod=None, border=(0.0, 0.0, 0.0, 0.0), exp_bias=0, swizzle=None):
        b = self.texture(tex)
        state = check_fetch(self.name, b, filter, address, lod_bias, lod, border, exp_bias)
        swz = check_swizzle(self.name, b, swizzle)
        if b.levels > 1:
            out = self._fetch_mips(tex, b, uv, offset, filter, address, signed, state)
        else:
            out = self._fetch_level0(tex, b, uv, offset, "bilinear" if filter == "trilinear" else filter,
                                     address, signed, state["border"])
        if state["exp_bias"]:
            out = out * np.float32(2.0 ** state["exp_bias"])
        out = swizzled(out, swz)
        return Val(self, self._stored(out), out.shape[-1])

    def _fetch_level0(self, tex, b, uv, offset, filter, address, signed, border) -> np.ndarray:
        """A fetch of a one-level texture: its values, its coordinates recorded."""
        data = self.texels[tex]
        if isinstance(data, (list, tuple)):  # its one level as a list
            data = mips.chain_of(b, data)[0]
        wrap = address == "wrap"
        bc = np.asarray(border, np.float32) if address == "border" else None
        if data.ndim == 3 and data.dtype == np.float32 and uv.data.ndim >= 2:
            u, v, out = fetch(data, uv.data, (b.width, b.height), offset, filter, wrap, signed, bc)
            self.fetch_coords.append(self._shared_coords(uv.data, (b.width, b.height), offset, address, u, v))
            return out
        u = uv.data[..., 0].astype(np.float64) * b.width + offset[0]
        v = uv.data[..., 1].astype(np.float64) * b.height + offset[1]
        u, v = texel_coords(u, v, b.width, b.height, wrap=wrap)
        self.fetch_coords.append((u.astype(np.float32), v.astype(np.float32)))
        out = sample(data, u, v, filter, wrap=wrap) if bc is None else sample_border(data, u, v, filter, bc)
        return out * 2.0 - 1.0 if signed else out

    def _fetch_mips(self, tex, b, uv, offset, filter, address, signed, state) -> np.ndarray:
        """A fetch of a mip-mapped texture (``mips.fetch_mips``), its chain made once per run."""
        chain = self._chains.get(tex)
        if chain is None:
            chain = self._chains[tex] = mips.chain_of(b, self.texels[tex])
        grid = np.broadcast_to(uv.data, (self.height, self.width, uv.data.shape[-1]))
        u, v, out, coarse = mips.fetch_mips(chain, b, grid, offset, filter, address, state["border"],
                                            signed, state["lod_bias"], state["lod"])
        if coarse is not None:
            self.fetch_coarse[len(self.fetch_coords)] = coarse
        self.fetch_coords.append((u, v))
        return out

    def _compare_fetch(self, tex, coord, offset):
        """``shadow_pcf``: one coordinate entry (the texel-space u, v, as a bilinear fetch's)."""
        b = self.texture(tex)
        c = coord.data
        u = c[..., 0].astype(np.float64) * b.width + offset[0]
        v = c[..., 1].astype(np.float64) * b.height + offset[1]
        u, v = texel_coords(u, v, b.width, b.height)
        self.fetch_coords.append((u.astype(np.float32), v.astype(np.float32)))
        out = pcf(self.texels[tex][..., 0], u, v, c[..., 2])
        return Val(self, self._stored(out), 1)

    def _shared_coords(self, uv: np.ndarray, size, offset, address: str, u, v) -> tuple:
        """The fetch's texel coordinates, as the very arrays of an earlier fetch of this run at
        the same ``uv`` array, texture size, offset and addressing (equal by construction), so
        fetches of several textures at one coordinate hold one copy of it, not one each. The
        ``uv`` array is held weakly: an id is matched only while its array lives, and a shader
        done with a coordinate frees it (a loop of fetches at moving coordinates, as HBAO's
        steps, would otherwise hold every step's)."""
        key = (id(uv), size, (float(offset[0]), float(offset[1])), address)
        seen = self._coords.get(key)
        if seen is not None and seen[0]() is uv:
            return seen[1]
        self._coords[key] = (weakref.ref(uv), (u, v))
        return u, v

    def export(self, target, v):
        self._no_branch("an export")
        self.outputs[int(target)] = v.data

    def loop(self, count, body, init, start=0, step=1, bound="aL"):
        """Runs the body ``count`` times; each run reuses the same a0 read and branch ids, as
        the trace of the body (recorded once) does. ``bound="uniform"``: the index is the
        counter's value."""
        check_bound(bound)
        self._no_branch("a loop")
        carried = init
        first, first_branch = self._next_a0_read, self._next_branch
        after, after_branch = first, first_branch
        for i in range(int(count)):
            self._next_a0_read, self._next_branch = first, first_branch
            index = (LoopIndex(-1, start + i * step) if bound == "aL"
                     else self.const(float(start + i * step)))
            carried = body(index, carried)
            after, after_branch = self._next_a0_read, self._next_branch
        self._next_a0_read, self._next_branch = after, after_branch
        return carried

    def _open_branch(self, bid, cond):
        """Records which pixels take ``then`` in this run of the branch (NaN takes ``otherwise``)."""
        take = np.broadcast_to(np.asarray(cond.data)[..., 0] >= 0, (self.height, self.width))
        self.branch_masks.setdefault(bid, []).append(np.ascontiguousarray(take))

    def _side_value(self, v):
        return v

    def _select(self, bid, then_v, else_v):
        take = self.branch_masks[bid][-1]
        shape = (self.height, self.width, then_v.comps)
        out = np.where(take[..., None], np.broadcast_to(then_v.data, shape),
                       np.broadcast_to(else_v.data, shape))
        return Val(self, out.astype(np.float32, copy=False), then_v.comps)

    def consts(self, name, values) -> ConstArray:
        """As ``Backend.consts``; ``values`` of shape (draws, registers, comps) are batched
        constants: one array of ``registers`` registers (what the trace declares) whose contents
        each pixel reads from its own draw's row (``const_rows``)."""
        arr = np.asarray(values, dtype=np.float32)
        if arr.ndim != 3:
            return super().consts(name, values)
        if self.const_rows is None:
            raise GpusimError(f"shader {self.name}: batched constants {name!r} without per-pixel rows")
        if arr.shape[2] < 4:
            full = np.zeros(arr.shape[:2] + (4,), np.float32)
            full[..., :arr.shape[2]] = arr
            arr = full
        reg = self._next_const
        self._next_const += arr.shape[1]
        self._declare_const(name, reg, arr.shape[1])
        return BatchedConstArray(self, name, reg, arr)

    def const_read(self, arr, index):
        if isinstance(arr, BatchedConstArray):
            return self._batched_const_read(arr, index)
        shape = (self.height, self.width, 4)
        if isinstance(index, LoopIndex):
            k = index.value + index.offset
            return Val(self, np.broadcast_to(arr.values[clamp_index(k, len(arr))], shape), 4)
        if isinstance(index, AddressIndex):
            a0 = np.nan_to_num(index.reg.data[..., 0].astype(np.float64), nan=0.0) + index.offset
            a0 = np.clip(np.rint(a0), 0, len(arr) - 1).astype(register_dtype(len(arr)))
            self.a0_indices.setdefault(self._a0_read_id(), []).append(a0)
            return Val(self, arr.values[a0], 4)
        return Val(self, np.broadcast_to(arr.values[clamp_index(int(index), len(arr))], shape), 4)

    def _batched_const_read(self, arr: "BatchedConstArray", index) -> Val:
        """``const_read`` of batched constants: the register each pixel's draw would read
        (static, ``aL + k`` or per-pixel ``a0 + k``, clamped alike), from its own row."""
        rows = self.const_rows
        if isinstance(index, AddressIndex):
            a0 = np.nan_to_num(index.reg.data[..., 0].astype(np.float64), nan=0.0) + index.offset
            a0 = np.clip(np.rint(a0), 0, len(arr) - 1).astype(register_dtype(len(arr)))
            self.a0_indices.setdefault(self._a0_read_id(), []).append(a0)
            return Val(self, arr.values[rows, a0], 4)
        k = index.value + index.offset if isinstance(index, LoopIndex) else int(index)
        return Val(self, np.take(arr.values[:, clamp_index(k, len(arr))], rows, axis=0), 4)


class BatchedConstArray(ConstArray):
    """A constant array of many draws at once (``values``: draws x registers x 4): its length
    is a draw's register count; ``EvalBackend`` reads it per pixel through ``const_rows``."""

    def __len__(self) -> int:
        return self.values.shape[1]
