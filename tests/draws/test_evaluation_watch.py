"""``evaluation.watching``: a check told of every draw evaluated in its block, costed or not, and
of none only traced (the compiler's built-in test reads it to see every kernel the rows run)."""
import numpy as np

from gpusim.draws import evaluation
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.shader.formats import get_format
from gpusim.units.coverage import Coverage


def _flat(sh):
    sh.export(0, sh.interp("uv", 2).xyxy * 0.5)


def _draw(w=16, h=8):
    return Draw("flat", _flat, {}, {}, {}, [RenderTarget("rt", get_format("A8R8G8B8"), w, h)], Coverage(w, h))


def test_watchers_hear_evaluated_draws_only_inside_their_block():
    heard, outer = [], []
    with evaluation.watching(outer.append):
        with evaluation.watching(heard.append):
            a = run_draw(_draw())
            with evaluation.traced_only():
                run_draw(_draw())  # traced, not evaluated: not heard
        b = run_draw(_draw(8, 8))
    run_draw(_draw())  # after the blocks
    assert [id(r) for r in heard] == [id(a)]
    assert [id(r) for r in outer] == [id(a), id(b)]
    assert np.array_equal(a.outputs[0], run_draw(_draw()).outputs[0])


def test_without_pictures_a_run_makes_no_picture_or_listing_and_costs_the_same():
    from gpusim.machines import load_machine
    from gpusim.technique.params import make_params
    from passes.tiled_deferred import technique as td

    p = make_params(td.Params, {"width": 160, "height": 96, "lights": "every_tile"})
    x360 = load_machine("x360")
    with_pictures = td.run(p, x360, "vector")
    with evaluation.without_pictures():
        assert not evaluation.pictures() and not evaluation.listings() and evaluation.pixels()
        bare = td.run(p, x360, "vector")
    assert evaluation.pictures() and evaluation.listings()
    assert {"light_count", "classification"} <= set(with_pictures.images)
    assert not {"light_count", "classification"} & set(bare.images)
    assert with_pictures.listings and not bare.listings
    assert bare.total_ms == with_pictures.total_ms
    assert [(s.name, s.total_clk) for s in bare.steps] == [(s.name, s.total_clk) for s in with_pictures.steps]


def test_a_traced_level_lists_its_shaders_unless_no_listing_is_read():
    from gpusim.machines import load_machine
    from gpusim.technique.params import make_params
    from passes.tiled_deferred import technique as td

    p = make_params(td.Params, {"width": 160, "height": 96, "lights": "every_tile"})
    x360 = load_machine("x360")
    listed = td.run(p, x360, "roofline")
    with evaluation.without_pictures():
        bare = td.run(p, x360, "roofline")
    assert listed.listings and all(text.strip() for text in listed.listings.values())
    assert not bare.listings and bare.total_ms == listed.total_ms
