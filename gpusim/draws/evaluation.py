"""Whether draws are evaluated (their pixels computed) or only traced, and caches that know it.

A fidelity level that counts only the trace and the draw's coverage (``roofline``, ``analytic``:
``gpusim.cost.levels.EVALUATES_PIXELS``) has no use for the pixels, so its runs do not compute
them: under ``traced_only()`` ``gpusim.draws.draw.run_draw`` traces the shader and records the
draw's coverage, and leaves the shader unevaluated (``DrawRun.evaluated`` False: no fetch
coordinates, branch masks or a0 indices; targets hold what they held, else zero; every covered
pixel passes the draw's tests). The flag is a context variable, so the code between a level and
its draws (a technique's ``run``, its frame graph) needs no parameter for it.

A technique that keeps evaluations between runs (a ``functools.lru_cache`` of its draws) would
hand a traced-only run to a level that reads pixels, or the reverse; ``cache`` is an
``lru_cache`` keyed by the flag as well, so each kind is kept apart (the costing also refuses a
traced-only run at a level that reads pixels: ``gpusim.cost.costing.cost_draw``).
"""
from __future__ import annotations

import contextlib
import functools
from contextvars import ContextVar
from typing import Callable, Iterator

from gpusim.io.scoped import holding

_PIXELS: ContextVar[bool] = ContextVar("gpusim_evaluate_pixels", default=True)


def pixels() -> bool:
    """Whether draws run now are evaluated (True, the default) or only traced."""
    return _PIXELS.get()


@contextlib.contextmanager
def evaluating(on: bool) -> Iterator[None]:
    """Run the block with draws evaluated (``on``) or only traced (not ``on``): traced only, the
    storage round trips run in numpy (``formats.kernel_round_trips``), no kernel loaded for them."""
    from gpusim.shader import formats  # deferred: numpy, which the CLI's start-up does not load

    with holding(_PIXELS, bool(on)), formats.kernel_round_trips(on):
        yield


def traced_only() -> contextlib.AbstractContextManager:
    """Run the block with draws traced, not evaluated (``evaluating(False)``)."""
    return evaluating(False)


_PICTURES: ContextVar[bool] = ContextVar("gpusim_make_pictures", default=True)


def pictures() -> bool:
    """Whether a run now makes its pictures (``FrameResult.images``): where draws are evaluated,
    unless the caller reads no picture (``without_pictures``)."""
    return _PICTURES.get() and pixels()


_LISTINGS: ContextVar[bool] = ContextVar("gpusim_make_listings", default=True)


def listings() -> bool:
    """Whether a frame now writes its scheduled shader listings (``FrameResult.listings``),
    at every level, unless the caller reads none (``without_pictures``)."""
    return _LISTINGS.get()


@contextlib.contextmanager
def without_pictures() -> Iterator[None]:
    """Run the block with no pictures or listings made: what reads only the numbers (``gpusim
    reproduce`` without ``--out``, a sweep's points) does not pay for tone mapping, heatmaps and
    float64 reference images (2.7 s of a reproduction), nor for scheduling programs only a
    listing reads (a traced level schedules none otherwise: 0.46 s of a roofline
    reproduction)."""
    with holding(_PICTURES, False), holding(_LISTINGS, False):
        yield


_WATCHERS: ContextVar[tuple[Callable, ...]] = ContextVar("gpusim_evaluation_watchers", default=())


@contextlib.contextmanager
def watching(fn: Callable) -> Iterator[None]:
    """Run the block with ``fn(run)`` told of every draw evaluated in it (``run_draw``'s
    ``DrawRun``), costed or not: a check that must see every kernel a run computes pixels with
    (a pass evaluated for its image alone is never costed, so a cost listener never hears it)."""
    with holding(_WATCHERS, _WATCHERS.get() + (fn,)):
        yield


def heard(run) -> None:
    """Tell the watchers (``watching``) of the evaluated ``run``."""
    for fn in _WATCHERS.get():
        fn(run)


def scene_gbuffer(scene: str, width: int | None = None, height: int | None = None):
    """The G-buffer of ``scene`` (a built-in name or a file) at ``width`` x ``height`` (None:
    its camera's) as the draws run now need it: rasterized where draws are evaluated, else
    ``GBuffer.covered`` of its camera (every pixel covered, no sky, nothing rasterized). Not
    cached: a technique caches it with ``cache``."""
    from gpusim.scene.format import load_scene  # deferred: numba kernels
    from gpusim.scene.gbuffer import GBuffer

    if pixels():
        from gpusim.scene.raster import render  # deferred: numba kernels

        return render(scene, width, height)
    return GBuffer.covered(load_scene(scene).camera.resized(width, height))


def cache(maxsize: int | None = 128) -> Callable[[Callable], Callable]:
    """``functools.lru_cache(maxsize)`` whose key also holds ``pixels()`` and ``pictures()``: a
    function returning evaluated draws keeps its traced-only results apart, and one that makes
    pictures only where they are read keeps its results without them apart. The wrapper has
    ``cache_clear`` and ``cache_info`` (so ``gpusim.technique.protocol.forget_evaluations``
    clears it) and ``__wrapped__`` (the undecorated function)."""

    def decorate(fn: Callable) -> Callable:
        @functools.lru_cache(maxsize=maxsize)
        def keyed(evaluated: bool, pictured: bool, *args, **kwargs):
            return fn(*args, **kwargs)

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            return keyed(pixels(), pictures(), *args, **kwargs)

        wrapper.cache_clear = keyed.cache_clear
        wrapper.cache_info = keyed.cache_info
        return wrapper

    return decorate
