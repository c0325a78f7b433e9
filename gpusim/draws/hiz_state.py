"""Hi-Z and Hi-stencil (Xenos) / Z-cull (RSX) as units with state: a coarse depth bound and a
stencil class per screen tile, the coarse test a draw meets before shading and the conservative
update as it writes. The reloads that rebuild them, and what a reload costs, are
``gpusim.cost.hiz_reload`` (a reload is costed as a draw).

The coarse depth keeps one bound per tile in a direction: ``LESS`` (for depth funcs LESS and
LESS_EQUAL) keeps the tile's farthest held depth and rejects a tile whose nearest incoming
depth lies beyond it; ``GREATER`` (GREATER, GREATER_EQUAL) keeps the nearest and rejects a tile
whose farthest incoming depth lies in front of it (hardware.md: Xenos Hi-Z per depth surface
LESS_EQUAL or GREATER_EQUAL [P] PUB; RSX ZCULL LESS or GREATER [P] RP). A draw whose depth
func runs the other way makes the bound useless until it is rebuilt (``valid`` False, rejecting
nothing) [D]: the ATI rule that a flipped compare direction disables Hi-Z until the next
clear, taken for both GPUs. The rebuild is a reload: on Xenos the talk's reverse reload (a
render target aliased on the depth buffer, HiZ func GREATER_EQUAL, a full-screen quad with a
NULL pixel shader and zfunc NEVER: Z-only work and no shading), on RSX a full-screen pass that
redraws the depth into itself (``gpusim.cost.hiz_reload.reload``).

The incoming depth of a tile is the range over the draw's covered pixels in it (the tightest a
rasterizer can know; a hardware plane-equation range is wider, and rejects no more). Bounds are
kept at the D24 values the buffer holds, not at the hardware's reduced Hi-Z precision.

A rejected tile costs no shading and no per-pixel depth test; testing the coarse state is free.
The coarse test never changes what a draw writes: a draw whose stencil ops change the buffer on
a failing pixel gets no coarse rejection [D] (a rejected tile would skip those ops).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gpusim.draws import render_state
from gpusim.errors import GpusimError
from gpusim.units import hiz as tiles
from gpusim.units.rop import msaa_tile_px

DIRECTIONS = ("LESS", "GREATER")
HI_STENCIL_FUNCS = ("EQUAL", "NOT_EQUAL")  # Xenos Hi-stencil, hardware.md [P] PUB
NONE_PASS, ALL_PASS, MIXED = 0, 1, 2  # a Hi-stencil tile's class against its func and ref


def direction_of(func: str) -> str | None:
    """The coarse direction a depth func needs (None: EQUAL, NEVER, ALWAYS, NOT_EQUAL need
    none and flip none)."""
    return {"LESS": "LESS", "LESS_EQUAL": "LESS", "GREATER": "GREATER",
            "GREATER_EQUAL": "GREATER"}.get(func)


def tile_px(machine, samples: int = 1) -> tuple[int, int]:
    """The coarse tile in pixels at ``samples`` per pixel: a tile covers a fixed number of
    samples. Xenos 32x16 px at 1x, 32x8 at 2x, 16x8 at 4x (hardware.md [P] PUB). RSX [D]: its
    ZCULL compare granularity is not public (``hiz_tile_w_px``/``h_px`` are model choices); an
    RSX 2x surface holds its two samples side by side in x (its pitch doubles), so 2x halves
    the width, 4x (2x2) halves both."""
    render_state._one_of("MSAA samples", samples, render_state.MSAA_SAMPLES)
    w, h = int(machine["hiz_tile_w_px"]), int(machine["hiz_tile_h_px"])
    if machine.coarse_depth == "hiz":
        return msaa_tile_px(w, h, samples)
    return (w, h) if samples == 1 else (max(1, w // 2), h if samples == 2 else max(1, h // 2))


def _check_tile(tile: tuple[int, int]) -> tuple[int, int]:
    w, h = tile
    if not (isinstance(w, (int, np.integer)) and isinstance(h, (int, np.integer)) and w > 0 and h > 0):
        raise GpusimError(f"Hi-Z tile {tile!r}: not two positive pixel counts")
    return int(w), int(h)


@dataclass(frozen=True)
class HiZ:
    """The coarse depth of a depth buffer: ``bound`` (tiles_y, tiles_x) float32, the tile's
    farthest held depth (``direction`` LESS) or nearest (GREATER), over a ``width`` x
    ``height`` screen in tiles of ``tile_w_px`` x ``tile_h_px``. ``valid`` False: made useless
    by a flipped depth func, it rejects nothing until rebuilt."""

    direction: str
    bound: np.ndarray
    tile_w_px: int
    tile_h_px: int
    width: int
    height: int
    valid: bool = True

    def __post_init__(self):
        render_state._one_of("Hi-Z direction", self.direction, DIRECTIONS)
        _check_tile((self.tile_w_px, self.tile_h_px))
        if self.bound.shape != tiles.tile_grid(self.height, self.width, self.tile_w_px, self.tile_h_px):
            raise GpusimError(f"Hi-Z bound {self.bound.shape}: not the tile grid of a "
                              f"{self.width}x{self.height} screen in {self.tile_w_px}x"
                              f"{self.tile_h_px} tiles")

    @staticmethod
    def from_depth(depth: np.ndarray, tile: tuple[int, int], direction: str) -> "HiZ":
        """The exact coarse depth of a held ``depth`` (H, W): what a clear or a reload leaves."""
        render_state._one_of("Hi-Z direction", direction, DIRECTIONS)
        w, h = _check_tile(tile)
        every = np.ones(depth.shape, bool)
        reduce = tiles.tile_max if direction == "LESS" else tiles.tile_min
        return HiZ(direction, reduce(depth, every, w, h), w, h, depth.shape[1], depth.shape[0])

    @staticmethod
    def cleared(width: int, height: int, tile: tuple[int, int], direction: str,
                depth: float = 1.0) -> "HiZ":
        """The coarse depth after a depth clear to ``depth`` (rounded to D24)."""
        d = np.full((height, width), render_state.d24(np.float32(depth)), np.float32)  # one rounding
        return HiZ.from_depth(d, tile, direction)

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width


@dataclass(frozen=True)
class HiStencil:
    """The coarse stencil: each tile's class (``NONE_PASS``, ``ALL_PASS``, ``MIXED``) of its
    held stencil against ``ref func held`` (Xenos Hi-stencil: func EQUAL or NOT_EQUAL with a
    reference, hardware.md [P] PUB; RSX binds a stencil cull func, ref and mask with its ZCULL,
    ps3dev/PSL1GHT ppu/include/rsx/gcm_sys.h CELL_GCM_SCULL_SFUNC_*, modelled with the Xenos
    pair only [D])."""

    func: str
    ref: int
    classes: np.ndarray  # (tiles_y, tiles_x) int8
    tile_w_px: int
    tile_h_px: int
    width: int
    height: int

    def __post_init__(self):
        render_state._one_of("Hi-stencil func", self.func, HI_STENCIL_FUNCS)
        render_state._byte("Hi-stencil ref", self.ref)
        _check_tile((self.tile_w_px, self.tile_h_px))
        if self.classes.shape != tiles.tile_grid(self.height, self.width, self.tile_w_px, self.tile_h_px):
            raise GpusimError(f"Hi-stencil classes {self.classes.shape}: not the tile grid of a "
                              f"{self.width}x{self.height} screen")

    @staticmethod
    def from_stencil(stencil: np.ndarray, tile: tuple[int, int], func: str, ref: int) -> "HiStencil":
        """The exact classes of a held ``stencil`` (H, W): what a Hi-stencil reload leaves."""
        render_state._one_of("Hi-stencil func", func, HI_STENCIL_FUNCS)
        render_state._byte("Hi-stencil ref", ref)
        w, h = _check_tile(tile)
        passing = render_state.compare(func, np.uint8(ref), stencil)
        n_pass = tiles.tile_count(passing, w, h)
        n_all = tiles.tile_count(np.ones(stencil.shape, bool), w, h)
        classes = np.where(n_pass == 0, NONE_PASS, np.where(n_pass == n_all, ALL_PASS, MIXED))
        return HiStencil(func, ref, classes.astype(np.int8), w, h, stencil.shape[1], stencil.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width


@dataclass(frozen=True)
class Coarse:
    """The coarse state a depth-stencil buffer carries between draws: its Hi-Z (or Z-cull) and
    its Hi-stencil, either absent."""

    z: HiZ | None = None
    stencil: HiStencil | None = None

    def __post_init__(self):
        if self.z is not None and not isinstance(self.z, HiZ):
            raise GpusimError(f"coarse state z: {self.z!r} is not a HiZ")
        if self.stencil is not None and not isinstance(self.stencil, HiStencil):
            raise GpusimError(f"coarse state stencil: {self.stencil!r} is not a HiStencil")
        if self.z is not None and self.stencil is not None and self.z.shape != self.stencil.shape:
            raise GpusimError(f"coarse state: Hi-Z {self.z.shape} and Hi-stencil "
                              f"{self.stencil.shape} are not one screen")

    @property
    def shape(self) -> tuple[int, int] | None:
        part = self.z or self.stencil
        return None if part is None else part.shape


@dataclass(frozen=True)
class CoarseTest:
    """What the coarse test of one draw did: ``kept`` (H, W) the covered pixels of the tiles
    not rejected (what goes on to shading and the per-pixel test), ``tiles_rejected`` of the
    ``tiles_touched`` tiles the draw covers."""

    kept: np.ndarray
    tiles_rejected: int
    tiles_touched: int


def _rejects_allowed(state: render_state.RenderState) -> bool:
    """No coarse rejection for a draw whose stencil changes a failing pixel [D]."""
    st = state.stencil
    return not (st.writes and (st.fail_op, st.depth_fail_op) != ("KEEP", "KEEP"))


def _z_rejected(z: HiZ, func: str, incoming: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(tiles_y, tiles_x) bool: tiles where no covered pixel can pass ``func`` against any
    depth the bound allows."""
    w, h = z.tile_w_px, z.tile_h_px
    if z.direction == "LESS":
        near = tiles.tile_min(incoming, covered, w, h)
        return near >= z.bound if func == "LESS" else near > z.bound
    far = tiles.tile_max(incoming, covered, w, h)
    return far <= z.bound if func == "GREATER" else far < z.bound


def coarse_test(coarse: Coarse, state: render_state.RenderState, incoming: np.ndarray | None,
                covered: np.ndarray) -> CoarseTest:
    """The coarse test of a draw under ``state`` covering ``covered`` (H, W) at the D24
    ``incoming`` depth (None: not known before shading, an oDepth export, or no depth): Hi-Z
    rejects the tiles its bound proves fail the depth func (a valid bound, the func's direction
    the bound's, or EQUAL); Hi-stencil the NONE_PASS tiles of a draw testing the same func and
    ref with the full read mask."""
    shape = coarse.shape
    if shape is not None and shape != covered.shape:
        raise GpusimError(f"coarse state of a {shape[1]}x{shape[0]} screen against a "
                          f"{covered.shape[1]}x{covered.shape[0]} draw")
    part = coarse.z or coarse.stencil
    if part is None:
        return CoarseTest(covered, 0, 0)
    w, h = part.tile_w_px, part.tile_h_px
    touched = tiles.tile_any(covered, w, h)
    rejected = np.zeros_like(touched)
    if _rejects_allowed(state):
        z, ds = coarse.z, state.depth
        if (z is not None and z.valid and incoming is not None
                and (direction_of(ds.func) == z.direction or ds.func == "EQUAL")):
            rejected |= _z_rejected(z, ds.func, incoming, covered)
        hs, st = coarse.stencil, state.stencil
        if (hs is not None and st.enabled and st.func == hs.func and st.ref == hs.ref
                and st.read_mask == 0xFF):
            rejected |= _tile_classes(hs, w, h) == NONE_PASS
    rejected &= touched
    kept = covered & ~tiles.tile_pixels(rejected, w, h, *covered.shape)
    return CoarseTest(kept, int(rejected.sum()), int(touched.sum()))


def tiles_touched(coarse: Coarse, covered: np.ndarray) -> int:
    """The coarse tiles a draw covering ``covered`` (H, W) meets (``coarse_test``'s touched
    count), from its coverage alone: what a level that evaluates no pixel charges the coarse test
    with, none of them rejected (``gpusim.draws.draw.traced_run``)."""
    part = coarse.z or coarse.stencil
    if part is None:
        return 0
    shape = coarse.shape
    if shape is not None and shape != covered.shape:
        raise GpusimError(f"coarse state of a {shape[1]}x{shape[0]} screen against a "
                          f"{covered.shape[1]}x{covered.shape[0]} draw")
    return int(tiles.tile_any(covered, part.tile_w_px, part.tile_h_px).sum())


def _tile_classes(hs: HiStencil, w: int, h: int) -> np.ndarray:
    if (hs.tile_w_px, hs.tile_h_px) != (w, h):
        raise GpusimError(f"coarse state: Hi-Z tiles {w}x{h} and Hi-stencil tiles "
                          f"{hs.tile_w_px}x{hs.tile_h_px} differ")
    return hs.classes


def update(coarse: Coarse, state: render_state.RenderState, before: render_state.DepthStencil,
           after: render_state.DepthStencil, written: np.ndarray) -> Coarse:
    """The coarse state after a draw that left ``after`` from ``before``, its depth written on
    ``written`` (H, W) when its state writes depth. Hi-Z: a draw whose func runs against the
    bound's direction makes it useless; written depth moves the bound conservatively (a tile
    written whole takes the written range's far end, LESS, or near end, GREATER; a tile written
    in part widens its bound to take it in). Hi-stencil: a tile whose stencil changed becomes
    MIXED."""
    z, hs = coarse.z, coarse.stencil
    if z is not None:
        if direction_of(state.depth.func) not in (None, z.direction):
            z = replace(z, valid=False)
        elif z.valid and state.depth.write and written.any():
            z = _widen(z, after.depth, written)
    if hs is not None and (after.stencil is not before.stencil):
        changed = tiles.tile_any(after.stencil != before.stencil, hs.tile_w_px, hs.tile_h_px)
        if changed.any():
            hs = replace(hs, classes=np.where(changed, MIXED, hs.classes).astype(np.int8))
    return Coarse(z, hs)


def _widen(z: HiZ, depth: np.ndarray, written: np.ndarray) -> HiZ:
    w, h = z.tile_w_px, z.tile_h_px
    n_written = tiles.tile_count(written, w, h)
    whole = n_written == tiles.tile_count(np.ones(written.shape, bool), w, h)
    some = n_written > 0
    if z.direction == "LESS":
        far = tiles.tile_max(depth, written, w, h)
        bound = np.where(whole, far, np.where(some, np.maximum(z.bound, far), z.bound))
    else:
        near = tiles.tile_min(depth, written, w, h)
        bound = np.where(whole, near, np.where(some, np.minimum(z.bound, near), z.bound))
    return replace(z, bound=bound.astype(np.float32))
