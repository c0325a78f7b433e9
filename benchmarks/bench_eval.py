"""Speed of shader evaluation: ``python benchmarks/bench_eval.py`` prints the figures.

- The 640x360 9-tap bilinear blur pass (``ssao_blur`` variant ``gauss9_bilinear_r8``): its
  ``run_draw`` (evaluate + trace) and the evaluation alone, next to a numpy 9-tap pass over the
  same pixels (the floor the interpreter is measured against).
- The SSAO technique's evaluation (``passes/ssao/technique.py`` ``evaluate_gbuffer``) on its G-buffer.
- Tiled deferred with ``--lights`` extra lights (x360's lights per draw): the light culling
  pass's evaluation (``tiled_classify.evaluate_culling``) and the culled tile light draws'
  (``tiled_lights.evaluate_tiles``).
Best and median of N, compiled kernels (a first call is made before timing).
"""
from __future__ import annotations

import argparse

import numpy as np

from timing import best_of  # benchmarks/timing.py
from gpusim.draws.draw import run_draw
from gpusim.technique.params import make_params
from gpusim.shader.lang import eval_shader
from passes.ssao import technique as ssao
from passes.ssao_blur import technique as ssao_blur


def numpy_9tap(src: np.ndarray) -> np.ndarray:
    """A horizontal 9-tap weighted sum in plain numpy (clamped edges), float32."""
    pad = np.pad(src, ((0, 0), (4, 4)), mode="edge")
    acc = np.zeros_like(src)
    for k, w in enumerate(np.array([1, 8, 28, 56, 70, 56, 28, 8, 1], np.float32) / 256):
        acc += pad[:, k:k + src.shape[1]] * w
    return acc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--lights", type=int, default=1000, help="tiled deferred's extra_lights")
    args = ap.parse_args()
    p = make_params(ssao_blur.Params, {"variant": "gauss9_bilinear_r8"})
    _, done = ssao_blur.evaluate(p)
    d = done[0].run.draw
    w, h = d.coverage.width, d.coverage.height
    run_draw(d)
    lo, med = best_of(lambda: run_draw(d), args.repeat)
    print(f"blur_h {w}x{h} run_draw: best {lo * 1e3:7.1f} ms, median {med * 1e3:7.1f} ms")
    lo, med = best_of(lambda: eval_shader(d.name, d.shader, d.textures, d.texels, w, h, d.viewport,
                                          **d.params), args.repeat)
    print(f"blur_h {w}x{h} evaluate: best {lo * 1e3:7.1f} ms, median {med * 1e3:7.1f} ms")
    src = next(iter(d.texels.values()))[..., 0].copy()
    lo, med = best_of(lambda: numpy_9tap(src), args.repeat)
    print(f"numpy 9-tap {w}x{h}   : best {lo * 1e3:7.1f} ms, median {med * 1e3:7.1f} ms")
    sp = make_params(ssao.Params, {})
    gb = ssao.gbuffer(sp)
    ssao.evaluate_gbuffer(gb, sp)
    lo, med = best_of(lambda: ssao.evaluate_gbuffer(gb, sp), max(1, args.repeat // 2))
    print(f"ssao evaluate_gbuffer {gb.width}x{gb.height}: best {lo:6.2f} s, median {med:6.2f} s")
    tiled(args.lights, max(1, args.repeat // 2))


def tiled(extra_lights: int, repeat: int) -> None:
    """The tiled deferred culling and tile light evaluations at ``extra_lights`` extra lights."""
    from gpusim.machines import load_machine
    from passes.tiled_deferred import classify as tiled_classify, technique as td, lights as tiled_lights
    from passes.tiled_deferred import lighting_shaders as shaders

    p = make_params(td.Params, {"extra_lights": extra_lights})
    m = load_machine("x360")
    per = {k: td.lights_per_draw(m, k, p.specular, p.indexing) for k in shaders.LIGHT_TYPES}
    gb = td.gbuffer(p.scene, p.width, p.height)
    _, cls = td.classification(p.scene, p.width, p.height)
    planes = tiled_classify.mini_frusta(cls, gb.camera, gb.width, gb.height)
    lights = td.frame_lights(p)
    spheres = td.culling_spheres(lights)
    lo, med = best_of(lambda: tiled_classify.evaluate_culling(planes, cls.sky_tiles, spheres), repeat)
    print(f"tiled {extra_lights} lights evaluate_culling: best {lo:6.2f} s, median {med:6.2f} s")
    _, cul = tiled_classify.evaluate_culling(planes, cls.sky_tiles, spheres)
    inp = tiled_lights.gbuffer_inputs(gb)
    lo, med = best_of(lambda: tiled_lights.evaluate_tiles(inp, list(lights), cul.visible, cls.zmin.shape[1],
                                                          td.TILE_PX, per, p.specular, p.indexing), repeat)
    print(f"tiled {extra_lights} lights evaluate_tiles  : best {lo:6.2f} s, median {med:6.2f} s")


if __name__ == "__main__":
    main()
