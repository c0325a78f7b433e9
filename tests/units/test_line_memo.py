"""The line counts remembered by their coordinates' content: equal content finds them, any
other bit does not, what is kept is read-only and bounded."""
import numpy as np

from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.units import line_memo, same_content, texture
from gpusim.units.coverage import Coverage


def test_digest_is_of_content_shape_and_type():
    rng = np.random.default_rng(3)
    a = rng.random((37, 53), dtype=np.float32)
    assert same_content.digest(a) == same_content.digest(a.copy())
    assert same_content.digest(a) == same_content.digest(np.asfortranarray(a))  # the values, not the layout
    b = a.copy()
    b.view(np.uint32)[11, 7] ^= 1  # one bit
    assert same_content.digest(a) != same_content.digest(b)
    assert same_content.digest(a) != same_content.digest(a.reshape(53, 37))
    assert same_content.digest(a) != same_content.digest(a.view(np.int32))
    odd = np.ones(7, np.bool_)  # a length that is no multiple of 4 bytes
    assert same_content.digest(odd) != same_content.digest(np.ones(8, np.bool_))


def test_equal_coordinates_are_counted_once_and_the_same():
    line_memo.forget()
    rng = np.random.default_rng(4)
    u = rng.random((24, 40), dtype=np.float32) * 64
    v = rng.random((24, 40), dtype=np.float32) * 64
    tex = TextureBinding("t", get_format("A8R8G8B8"), 64, 64)
    cov = Coverage(40, 24)
    first = texture.lines_per_vector(u, v, tex, "bilinear", cov, 32, 32)
    again = texture.lines_per_vector(u.copy(), v.copy(), tex, "bilinear", cov, 32, 32)
    assert all(np.array_equal(x, y) for x, y in zip(first, again))
    assert not again[0].flags.writeable
    line_memo.forget()
    fresh = texture.lines_per_vector(u, v, tex, "bilinear", cov, 32, 32)
    assert all(np.array_equal(x, y) for x, y in zip(first, fresh))
    near = TextureBinding("t", get_format("A8R8G8B8"), 1024, 1024)
    x, y = np.meshgrid(np.arange(40, dtype=np.float32) + 0.5, np.arange(24, dtype=np.float32) + 0.5)
    base = texture.lines_per_vector(x, y, near, "point", cov, 32, 32)
    moved = x.copy()
    moved[0, 0] = 900.5  # one pixel's fetch far off: one more line
    other = texture.lines_per_vector(moved, y, near, "point", cov, 32, 32)
    assert len(other[1]) == len(base[1]) + 1 and other[0][0] == base[0][0] + 1


def test_what_is_kept_stays_within_its_bound(monkeypatch):
    line_memo.forget()
    monkeypatch.setattr(line_memo, "KEPT_BYTES", 1000)
    for k in range(20):
        line_memo.keep(("k", k), (np.zeros(40, np.int64),))  # 320 bytes each
    assert line_memo._kept_bytes <= 1000 and len(line_memo._KEPT) == 3
    assert line_memo.recall(("k", 19)) is not None and line_memo.recall(("k", 0)) is None
    line_memo.forget()
