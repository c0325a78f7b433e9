"""One array for equal contents (``same_content.shared``): equal bytes share, any other bit or
shape does not, what is handed out is read-only, and entries that share give their memory up."""
import gc

import numpy as np

from gpusim.units import same_content


def test_equal_contents_are_one_array_and_read_only():
    rng = np.random.default_rng(5)
    a = rng.random((9, 13), dtype=np.float32)
    a[2, 3] = np.nan  # compared by bits: NaN shares too
    b = a.copy()
    (sa,) = same_content.shared([a])
    (sb,) = same_content.shared([b])
    assert sa is a and sb is a and not a.flags.writeable
    c = a.copy()
    c.view(np.uint32)[4, 4] ^= 1
    (sc,) = same_content.shared([c])
    assert sc is c
    (sr,) = same_content.shared([a.copy().reshape(13, 9)])
    assert sr is not a and sr.shape == (13, 9)


def test_equal_entries_of_one_kernel_array_free_the_rest():
    rng = np.random.default_rng(6)
    block = rng.random((4, 16, 16), dtype=np.float32)
    block[2] = block[0]
    block[3] = block[1]
    got = same_content.shared(list(block))
    assert got[2] is got[0] and got[3] is got[1]
    assert all(g.base is None for g in got)  # copied out: the 4-entry block is not held
    assert np.array_equal(np.stack(got), block)
    whole = rng.random((2, 8, 8), dtype=np.float32)
    kept = same_content.shared(list(whole))
    assert all(k.base is whole for k in kept)  # every entry distinct: views, nothing copied


def test_a_digest_is_remembered_only_while_its_array_lives():
    a = np.arange(64, dtype=np.float32)
    (s,) = same_content.shared([a])
    key = same_content.digest(s)
    assert same_content._DIGESTS[id(s)][1] == key
    n = id(s)
    del a, s
    gc.collect()
    assert n not in same_content._DIGESTS
