"""The one-pass fetch kernel (gpusim/shader/sample.py ``fetch``) against the numpy reference it
replaces: ``texel_coords`` then ``sample``, as ``EvalBackend.tfetch`` did them, bit for bit on
real and adversarial coordinates (NaN, infinities, huge, negative, texel edges), both filters,
both address modes, 1x1 and multi-channel textures, signed reads."""
from __future__ import annotations

import numpy as np
import pytest

from gpusim.shader.sample import fetch, sample, texel_coords


def _reference(texels, uv, size, offset, filt, wrap, signed):
    """The numpy path of ``EvalBackend.tfetch`` before the kernel (an independent reference)."""
    w, h = size
    with np.errstate(all="ignore"):
        u = uv[..., 0].astype(np.float64) * w + offset[0]
        v = uv[..., 1].astype(np.float64) * h + offset[1]
    u, v = texel_coords(u, v, w, h, wrap=wrap)
    out = sample(texels, u, v, filt, wrap=wrap)
    return u.astype(np.float32), v.astype(np.float32), out * 2.0 - 1.0 if signed else out


def _adversarial_uv(rng, w, h, n=4000):
    """[0, 1] coordinates with the hard cases mixed in: specials, huge, negative, texel edges and
    centres, and values a hair either side of them."""
    specials = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0, -1.0, 1e30, -1e30, 3.4e38,
                         -3.4e38, 1e-30, -1e-30, 1e-45, 0.5, 2.0, -2.0], np.float32)
    edges = np.concatenate([np.arange(-2, 2 * max(w, h) + 3) / (2.0 * max(w, h)),
                            np.arange(-2, w + 3) / w, np.arange(-2, h + 3) / h]).astype(np.float32)
    near = np.concatenate([np.nextafter(edges, np.float32(np.inf)),
                           np.nextafter(edges, np.float32(-np.inf))])
    pool = np.concatenate([specials, edges, near,
                           rng.uniform(-0.5, 1.5, n).astype(np.float32),
                           (rng.standard_normal(n) * 1e6).astype(np.float32)])
    return rng.choice(pool, (n // 40, 40, 2)).astype(np.float32)


def _same(a, b):
    assert a.dtype == b.dtype and a.shape == b.shape
    assert np.array_equal(a.view(np.uint32), b.view(np.uint32))


SIZES = [(1, 1), (5, 3), (7, 1), (1, 4), (64, 36)]


@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("filt", ["point", "bilinear"])
@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize("channels", [1, 2, 4])
def test_fetch_is_bit_identical_to_texel_coords_then_sample(size, filt, wrap, channels):
    rng = np.random.default_rng(size[0] * 31 + size[1] + channels)
    w, h = size
    texels = rng.uniform(-3, 3, (h, w, channels)).astype(np.float32)
    texels.flat[::7] = np.float32(1e38)
    uv = _adversarial_uv(rng, w, h)
    for offset in [(0.0, 0.0), (-1.3333, 0.0), (0.5, -0.5), (3.111, 1e9), (-1e300, np.inf)]:
        for signed in (False, True):
            got = fetch(texels, uv, size, offset, filt, wrap, signed)
            want = _reference(texels, uv, size, offset, filt, wrap, signed)
            for g, r in zip(got, want):
                _same(g, r)
    bound = (w + 1, 2 * h)  # a binding whose size is not the texel array's
    for g, r in zip(fetch(texels, uv, bound, (0.5, -0.5), filt, wrap, False),
                    _reference(texels, uv, bound, (0.5, -0.5), filt, wrap, False)):
        _same(g, r)


def test_fetch_on_real_images_and_strided_uv():
    """A smooth image and a pixel-centre uv taken as a strided view of a 4-component value."""
    rng = np.random.default_rng(7)
    h, w = 37, 61
    y, x = np.mgrid[0:h, 0:w]
    texels = np.stack([np.sin(x / 5.0) * np.cos(y / 3.0), (x * y) / (w * h)], -1).astype(np.float32)
    uv4 = np.empty((h, w, 4), np.float32)
    uv4[..., 0] = (x + 0.5) / w
    uv4[..., 1] = (y + 0.5) / h
    uv4[..., 2:] = rng.uniform(size=(h, w, 2))
    uv = uv4[..., :2]
    for filt in ("point", "bilinear"):
        for wrap in (False, True):
            for offset in [(0.0, 0.0), (1.3333333, 0.0), (0.0, -3.1111111), (-100.25, 17.5)]:
                got = fetch(texels, uv, (w, h), offset, filt, wrap)
                want = _reference(texels, uv, (w, h), offset, filt, wrap, False)
                for g, r in zip(got, want):
                    _same(g, r)


def test_fetch_of_a_broadcast_uv_keeps_its_shape():
    texels = np.arange(12, dtype=np.float32).reshape(3, 4, 1)
    uv = np.broadcast_to(np.array([0.3, 0.6], np.float32), (2, 5, 2))
    got = fetch(texels, uv, (4, 3), (0.0, 0.0), "bilinear")
    want = _reference(texels, uv, (4, 3), (0.0, 0.0), "bilinear", False, False)
    for g, r in zip(got, want):
        _same(g, r)


@pytest.mark.parametrize("filt", ["point", "bilinear"])
@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize("channels", [1, 4])
def test_a_large_strided_fetch_is_the_reference(filt, wrap, channels):
    """``fetch`` over 40,000 pixels of a strided uv (adversarial coordinates: NaN, infinities,
    huge, texel edges), at a bound size unlike the texels' and with signed reads, against the
    numpy reference."""
    rng = np.random.default_rng(channels * 4 + wrap * 2 + (filt == "point"))
    w, h = 64, 36
    texels = rng.uniform(-3, 3, (h, w, channels)).astype(np.float32)
    texels.flat[::7] = np.float32(1e38)
    uv4 = np.empty((200, 200, 4), np.float32)
    uv4[..., :2] = rng.choice(_adversarial_uv(rng, w, h).reshape(-1), (200, 200, 2))
    for size, offset, signed in [((w, h), (0.5, -0.5), False), ((w + 1, 2 * h), (-1.3333, 1e9), True)]:
        for g, r in zip(fetch(texels, uv4[..., :2], size, offset, filt, wrap, signed),
                        _reference(texels, uv4[..., :2], size, offset, filt, wrap, signed)):
            _same(g, r)
