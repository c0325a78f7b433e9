"""The talk's temporally stable SSAO (technique ``ssao``), with HBAO and the bilateral upsample.

Passes, on a G-buffer rendered from a scene (``gpusim.scene``):
1. ``linear_depth``: the 720p D24 depth to a 640x360 R16F texture of normalised linear depth
   (kZ, kW computed on the CPU; one division in the shader);
2. ``ao``: line-sampled volumetric obscurance [Loos10] at 640x360 with a 4x4 noise texture at 1:1
   and the sphere's radius projected over distance (``method="line"``); or random 3D point
   samples (``"point"``, the comparison of the stability study); or HBAO [Bavoil08]
   (``"hbao"``, at ``hbao_scale`` of the frame: half by default, as Battlefield 3 renders it,
   "in half resolution using half-resolution input depths", Bavoil and Andersson, "Stable SSAO in
   Battlefield 3 with Selective Temporal Filtering", GDC 2012);
3. ``blur_h``/``blur_v``: the fast blur of ``ssao_blur`` (``blur`` = its variant; on x360 the
   R8-as-ARGB variant with its resolve-remap fetches, ``ssao_blur.uses_remap``);
4. optionally ``bilateral_upsample`` of the AO to 720p (off by default, as in the talk), every
   pixel or (``bilateral_hi_stencil``) the tiles Hi-stencil lets through;
5. ``composite``: the AO multiplied into the 720p lighting buffer, sky tiles rejected by
   Hi-stencil before shading.
On x360 every pass but the composite is resolved to a texture for the next one.
Rows: ``ao_total.ssao.*.total_ms``, ``ssao_vs_hbao.ssao.x360.time_ratio`` and
``bilateral_upsample.ao.x360.total_ms``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from gpusim.draws import evaluation
from gpusim.technique.budget import MemoryEstimate, frame_estimate
from gpusim.scene.format import frame_size
from gpusim.draws.draw import Draw, RenderTarget, run_draw
from gpusim.graph.execute import run_graph
from gpusim.records.frame import FrameResult
from gpusim.graph.frame_graph import TARGET, UNNEEDED, FrameGraph, Rejection
from gpusim.machines import Machine
from gpusim.cost.pipeline import EvaluatedPass
from gpusim.records.rows import Row
from gpusim.shader.formats import get_format
from gpusim.shader.ir import TextureBinding
from gpusim.units import hiz
from gpusim.units.coverage import Coverage
from passes.ssao_blur import technique as ssao_blur
from passes.ssao import shaders

NAME = "ssao"
METHODS = ("line", "point", "hbao")
HBAO_SCALES = ("full", "half")
HBAO_LAYOUTS = ("auto", "soa", "scalar")
BILATERAL_WEIGHTS = ("depth_normal", "depth")
NORMAL_POWER = 32
"""Exponent of the normal-similarity weight ``sat(n_lo . n_hi) ** 32``: Shopf, "Mixed Resolution
Rendering" (GDC 2009), after Sloan et al., "Image-Based Proxy Accumulation for Real-Time Soft
Global Illumination" (Pacific Graphics 2007)."""
REPORT_SECTION = "passes.ssao.report:section"  # its section of the reproduction report
REPORT_DATA = "passes.ssao.report_data:collect"  # what that section shows beyond its rows' frames


@dataclass(frozen=True)
class Params:
    scene: str = field(default="boxes", metadata={"doc": "built-in scene name or a scene TOML file"})
    enabled: bool = field(default=True, metadata={"doc": "AO on; off leaves every pass out"})
    method: str = field(default="line", metadata={
        "choices": METHODS, "doc": "AO estimator: line samples [Loos10], 3D point samples, or HBAO"})
    samples: int = field(default=8, metadata={"min": 2, "max": 32,
                                              "only_with": {"method": ("line", "point")},
                                              "doc": "line or point samples per pixel, in symmetric pairs (odd counts round up)"})
    radius: float = field(default=0.6, metadata={"min": 1e-4, "max": 1e4,
                                                 "doc": "AO sphere radius, world units"})
    max_radius_px: float = field(default=24.0, metadata={
        "min": 1.0, "max": 256.0, "doc": "cap of the projected radius, AO-buffer pixels"})
    blur: str = field(default="gauss9_bilinear_argb", metadata={
        "choices": ssao_blur.VARIANTS, "doc": "blur variant (issue 2); the default is the fastest"})
    bilateral_upsample: bool = field(default=False, metadata={
        "doc": "edge-preserving upsample of the AO to 720p (the talk skips it)"})
    bilateral_support: int = field(default=2, metadata={
        "min": 2, "max": 4, "doc": "low-res taps per axis of the bilateral upsample (2: the 4 nearest)"})
    bilateral_weights: str = field(default="depth_normal", metadata={
        "choices": BILATERAL_WEIGHTS, "doc": "what weights each low-res sample of the bilateral "
        "upsample besides its bilinear weight: depth and normal similarity (Sloan et al. 2007, as "
        "Shopf's 'Mixed Resolution Rendering', GDC 2009, presents bilateral upsampling), or "
        "depth alone"})
    bilateral_hi_stencil: bool = field(default=False, metadata={
        "doc": "the bilateral upsample also rejects sky tiles with Hi-stencil (the talk describes "
        "Hi-stencil for the composite only; off: the upsample shades every pixel)"})
    depth_sigma: float = field(default=0.002, metadata={
        "only_with": {"bilateral_upsample": (True,)},
        "min": 1e-6, "max": 1.0, "doc": "bilateral depth tolerance, in normalised linear depth"})
    hbao_directions: int = field(default=8, metadata={"min": 1, "max": 32, "doc": "HBAO Nd",
                                                      "only_with": {"method": ("hbao",)}})
    hbao_steps: int = field(default=6, metadata={"min": 1, "max": 32, "doc": "HBAO Ns",
                                                 "only_with": {"method": ("hbao",)}})
    hbao_scale: str = field(default="half", metadata={
        "only_with": {"method": ("hbao",)},
        "choices": HBAO_SCALES, "doc": "HBAO resolution: half of the frame on half-res depths, as "
        "Battlefield 3 renders it (Bavoil and Andersson, GDC 2012), or the full frame"})
    hbao_layout: str = field(default="auto", metadata={
        "only_with": {"method": ("hbao",)},
        "choices": HBAO_LAYOUTS, "doc": "HBAO's registers: four directions per vec4 (soa, as vec4 "
        "code is written), one direction at a time (scalar), or auto: soa on Xenos, scalar on RSX, "
        "whose occupancy falls with live registers; the same AO either way"})
    width: int = field(default=0, metadata={"min": 0, "max": 4096,
                                            "doc": "frame width, px (0: the scene's)"})
    height: int = field(default=0, metadata={"min": 0, "max": 4096,
                                             "doc": "frame height, px (0: the scene's)"})


ROWS: list[Row] = [
    Row("ao_total.ssao.x360.total_ms", {}, "x360", "total_ms"),
    Row("ao_total.ssao.ps3.total_ms", {}, "ps3", "total_ms"),
    Row("ssao_vs_hbao.ssao.x360.time_ratio", {}, "x360", "total_ms", against={"method": "hbao"}),
    Row("bilateral_upsample.ao.x360.total_ms", {"bilateral_upsample": True}, "x360", "bilateral_ms"),
]


PEAK_PER_PX_BYTES = {"line": (450.0, 3.0), "point": (450.0, 3.0), "hbao": (700.0, 0.0)}
"""Resident bytes per frame pixel of a run by AO method, (fixed, per AO sample): the G-buffer,
every pass's output, the fetch coordinates of each sample and the left-out upsample and
composite. From ``benchmarks/bench_memory.py``'s fits (line, 8 samples: 451 bytes; HBAO: 564)
and runs at 1280x720 with 2, 8 and 32 samples (548, 561, 610 MB), rounded up; HBAO up to 700 for a
fresh install's first run, which compiles its kernels (621 MB measured at 960x540)."""


def peak_bytes(p: Params) -> MemoryEstimate:
    """The run's peak memory from its frame size and AO sample count (``gpusim.technique.budget``)."""
    w, h = frame_size(p.scene, p.width, p.height)
    fixed, per_sample = PEAK_PER_PX_BYTES[p.method]
    samples = p.samples + p.samples % 2
    lower = ("width", "height", "samples") if per_sample else ("width", "height")
    return frame_estimate(w, h, fixed + per_sample * samples, lower)


def gbuffer(p: Params):
    """The scene's G-buffer at the frame size (cached by scene and size, all that matter: the
    parameter sets of one scene share one G-buffer, not one copy each). Traced only
    (``gpusim.draws.evaluation``: a level that reads no pixel) the scene is not rasterized:
    every pixel is covered (no sky tile is rejected), ``GBuffer.covered``."""
    return _scene_gbuffer(p.scene, p.width, p.height)


@evaluation.cache(maxsize=4)
def _scene_gbuffer(scene: str, width: int, height: int):
    return evaluation.scene_gbuffer(scene, width or None, height or None)


def _texels(fmt_name: str, values: np.ndarray) -> np.ndarray:
    """``values`` stored at ``fmt_name``'s precision; traced only (``gpusim.draws.evaluation``)
    zeros of their shape, which no draw evaluates."""
    fmt = get_format(fmt_name)
    v = values if values.ndim == 3 else values[..., None]
    if not evaluation.pixels():
        return np.zeros(v.shape[:2] + (fmt.channels,), np.float32)
    return fmt.round_trip(v)


def _draw(name, fn, sp, textures: dict, target_fmt: str, size, coverage=None, blend="none",
          dest=None) -> EvaluatedPass:
    bindings = {k: TextureBinding(k, get_format(f), a.shape[1], a.shape[0])
                for k, (f, a) in textures.items()}
    texels = {k: _texels(f, a) for k, (f, a) in textures.items()}
    w, h = size
    cov = Coverage(w, h, coverage)
    draw = Draw(name, fn, sp, bindings, texels,
                [RenderTarget(name, get_format(target_fmt), w, h, blend)], cov,
                {} if dest is None else {0: dest})
    return EvaluatedPass(name, run_draw(draw))


def _camera_terms(gb, size):
    cam = gb.camera
    tan_y = math.tan(0.5 * cam.fov_y_rad)
    tan_x = tan_y * cam.aspect
    proj_px = 0.5 * size[1] / tan_y
    return cam, (tan_x, tan_y), proj_px


def evaluate(p: Params, machine: Machine | None = None):
    """``evaluate_gbuffer`` on the scene's G-buffer for ``machine`` (its blur at fp16 where
    ``ssao_blur.evaluates_fp16``; without a machine, at fp32), cached by the parameters the
    evaluation reads (``evaluation_params``): the same AO on both machines is evaluated once,
    and where the blur's images differ only the blur and the passes after it again."""
    return _evaluate(evaluation_params(p), ssao_blur.evaluates_fp16(p.blur, machine))


def evaluation_params(p: Params) -> Params:
    """``p`` with the fields the evaluation never reads set to their defaults: the HBAO fields
    unless the method is HBAO, the sample count when it is, and what only the frame graph reads
    (``enabled``, ``bilateral_hi_stencil``)."""
    d = Params()
    keep = {"enabled": d.enabled, "bilateral_hi_stencil": d.bilateral_hi_stencil}
    if p.method == "hbao":
        keep["samples"] = d.samples
    else:
        keep.update(hbao_directions=d.hbao_directions, hbao_steps=d.hbao_steps,
                    hbao_scale=d.hbao_scale, hbao_layout=d.hbao_layout)
    return replace(p, **keep)


@evaluation.cache(maxsize=16)
def _evaluate(p: Params, alu_fp16: bool = False):
    if not alu_fp16:
        return evaluate_gbuffer(gbuffer(p), p)
    images, passes, _, _ = _evaluate(p, False)  # the depth and the AO do not depend on it
    gb = gbuffer(p)
    first = [ep for ep in passes if ep.name in ("linear_depth", "ao")]
    kept = {k: images[k] for k in ("depth_view", "albedo", "ao_raw") if k in images}
    lin_tex = first[0].run.outputs[0][..., 0]
    return _after_ao(gb, p, kept, first, lin_tex, gb.depth().astype(np.float32), True, True)


def forget_evaluations() -> None:
    """Drop the kept evaluations (``gpusim.technique.registry.forget``); the G-buffers stay."""
    _evaluate.cache_clear()
    _remapped_blur.cache_clear()


@evaluation.cache(maxsize=4)
def _remapped_blur(p: Params) -> tuple:
    """The blur passes with resolve-remap fetches (``ssao_blur.uses_remap``) on the AO that
    ``evaluate`` computed: the same images as its blur, other passes."""
    return ssao_blur.blur_passes(evaluate(p)[0]["ao_raw"], p.blur, remapped=True)[1]


def evaluate_gbuffer(gb, p: Params, with_left_out: bool = True, alu_fp16: bool = False):
    """Images and evaluated passes of the AO pipeline on G-buffer ``gb`` (``p.scene`` unused):
    ``(images, passes, extras, size)``; extras holds passes costed only for what was left out
    (the unmasked composite, the skipped upsample), evaluated only ``with_left_out``.
    ``alu_fp16``: the blur evaluated for a machine with fp16 ALUs (``ssao_blur.blur_passes``)."""
    W, H = gb.width, gb.height
    cam = gb.camera
    kz_over_far, kw = cam.kZ / cam.far, cam.kW
    if evaluation.pixels():
        depth = gb.depth().astype(np.float32)
        images = {"depth_view": np.clip(gb.view_depth() / cam.far, 0, 1).astype(np.float32),
                  "albedo": gb.albedo}
    else:  # traced only (``gpusim.draws.evaluation``): no draw reads the depth, no picture
        depth, images = np.zeros((H, W), np.float32), {}
    passes: list[EvaluatedPass] = []
    ao_scale = 1 if (p.method == "hbao" and p.hbao_scale == "full") else 2
    aw, ah = max(1, W // ao_scale), max(1, H // ao_scale)
    lin = _draw("linear_depth", shaders.linear_depth, {"kz_over_far": kz_over_far, "kw": kw},
                {"depth": ("D24S8", depth)}, "R16F", (aw, ah))
    passes.append(lin)
    lin_tex = lin.run.outputs[0][..., 0]
    noise = shaders.noise_texture()
    cam, tan_half, proj_px = _camera_terms(gb, (aw, ah))
    tex = {"lindepth": ("R16F", lin_tex), "noise": ("A8R8G8B8", noise)}
    if p.method == "line":
        n = p.samples + (p.samples % 2)
        sp = {"pattern": shaders.line_sample_pattern(n), "radius_over_far": p.radius / cam.far,
              "proj_px": proj_px, "max_radius_px": p.max_radius_px,
              "far_over_radius": cam.far / p.radius, "size": (aw, ah)}
        ao = _draw("ao", shaders.ao_line, sp, tex, "R8", (aw, ah))
    elif p.method == "point":
        sp = {"pattern": shaders.point_sample_pattern(p.samples + p.samples % 2), "radius": p.radius,
              "far": cam.far, "tan_half": tan_half, "size": (aw, ah), "proj_px": proj_px,
              "max_radius_px": p.max_radius_px}
        ao = _draw("ao", shaders.ao_point, sp, tex, "R8", (aw, ah))
    else:
        sp = {"directions": p.hbao_directions, "steps": p.hbao_steps, "radius": p.radius,
              "far": cam.far, "tan_half": tan_half, "size": (aw, ah)}
        fn = shaders.hbao if p.hbao_layout == "scalar" else shaders.hbao_soa
        ao = _draw("ao", fn, sp, tex, "R8", (aw, ah))
    passes.append(ao)
    images["ao_raw"] = ao.run.outputs[0][..., 0]
    return _after_ao(gb, p, images, passes, lin_tex, depth, with_left_out, alu_fp16)


def _after_ao(gb, p: Params, images: dict, passes: list, lin_tex, depth, with_left_out: bool,
              alu_fp16: bool):
    """The blur of ``images["ao_raw"]`` and the passes after it, added to copies of the depth
    and AO stages' ``images`` and ``passes``: ``evaluate_gbuffer``'s result."""
    W, H = gb.width, gb.height
    images, passes = dict(images), list(passes)
    extras: dict[str, EvaluatedPass] = {}
    ao_scale = 1 if (p.method == "hbao" and p.hbao_scale == "full") else 2
    aw, ah = max(1, W // ao_scale), max(1, H // ao_scale)
    blur_images, blur = ssao_blur.blur_passes(images["ao_raw"], p.blur, alu_fp16=alu_fp16)
    passes.extend(blur)
    ao_img = blur_images.get("output", images["ao_raw"])
    images["ao"] = ao_img
    if ao_scale == 2 and (p.bilateral_upsample or with_left_out):
        upsample = _bilateral_upsample(gb, p, depth, lin_tex, ao_img, (aw, ah))
        if p.bilateral_upsample:
            passes.append(upsample)
            ao_img = upsample.run.outputs[0][..., 0]
            images["ao_upsampled"] = ao_img
        else:
            extras["bilateral_upsample"] = upsample
    if with_left_out:
        full = _draw("composite", shaders.composite, {}, {"ao": ("R8", ao_img)}, "A8R8G8B8", (W, H),
                     blend="multiply", dest=gb.albedo)
        extras["composite_unmasked"] = full
        images["composite_full"] = full.run.outputs[0]
    return images, tuple(passes), extras, (W, H)


def _bilateral_upsample(gb, p: Params, depth, lin_tex, ao_img, low_size) -> EvaluatedPass:
    """The bilateral upsample of ``ao_img`` to the frame; normal weights read the G-buffer
    normals, encoded as the A8R8G8B8 target stores them."""
    cam = gb.camera
    textures = {"depth": ("D24S8", depth), "ao": ("R8", ao_img), "lindepth": ("R16F", lin_tex)}
    power = NORMAL_POWER if p.bilateral_weights == "depth_normal" else 0
    if power:
        encoded = (gb.normal_view * 0.5 + 0.5).astype(np.float32) if evaluation.pixels() else \
            np.zeros(gb.normal_view.shape, np.float32)  # traced only: no draw reads them
        textures["normal"] = ("A8R8G8B8", np.concatenate([encoded, np.ones_like(encoded[..., :1])], -1))
    return _draw("bilateral_upsample", shaders.bilateral_upsample,
                 {"low_size": low_size, "kz_over_far": cam.kZ / cam.far, "kw": cam.kW,
                  "depth_sigma": p.depth_sigma, "support": p.bilateral_support,
                  "normal_power": power},
                 textures, "R8", (gb.width, gb.height))


def machine_layout(p: Params, machine: Machine) -> Params:
    """``p`` with ``hbao_layout="auto"`` resolved for ``machine``'s occupancy: four directions
    per vec4 where a GPR pool holds whole vectors (Xenos); one at a time where every live
    register cuts the fragments in flight (RSX), as the vec4 layout's registers would."""
    if p.hbao_layout != "auto":
        return p
    return replace(p, hbao_layout="soa" if machine.occupancy == "gpr_pool" else "scalar")


SKY_WHY = "sky only: rejected by Hi-stencil before shading"
UPSAMPLE_OFF = "off (the talk skips it: halos are not noticeable in action)"


def frame_graph(p: Params, machine: Machine) -> tuple[FrameGraph, dict]:
    """The AO frame on ``machine``: linear depth, AO, the blur, the bilateral upsample (declared
    always, live only when ``bilateral_upsample`` asks the composite to read it), and the
    composite into the lighting buffer with sky tiles rejected by Hi-stencil. The composite is
    the frame's output; with AO off nothing is asked for and every pass is left out."""
    p = machine_layout(p, machine)
    images, passes, extras, size = evaluate(p, machine)
    gb = gbuffer(p)
    tile = (int(machine["hiz_tile_w_px"]), int(machine["hiz_tile_h_px"]))
    mask = hiz.surviving_pixels(~gb.sky, *tile)
    rejected, tiles = hiz.tiles_rejected(~gb.sky, *tile)
    by_name = {ep.name: ep for ep in passes}
    graph = FrameGraph(NAME)
    graph.gpu("linear_depth", by_name["linear_depth"], reads=("depth",))
    graph.gpu("ao", by_name["ao"], reads=("linear_depth", "noise"))
    blur = [ep for ep in passes if ep.name.startswith("blur_")]
    if blur and ssao_blur.uses_remap(ssao_blur.Params(variant=p.blur), machine):
        blur = _remapped_blur(evaluation_params(p))
    ao = ssao_blur.add_blur(graph, blur, "ao")
    upsample = by_name.get("bilateral_upsample") or extras.get("bilateral_upsample")
    if upsample is not None:
        sky = Rejection(mask, f"bilateral_upsample: {rejected} of {tiles} Hi-stencil tiles", SKY_WHY)
        graph.gpu("bilateral_upsample", upsample, reads=("depth", ao, "linear_depth", "normal"),
                  reject=sky if p.bilateral_hi_stencil else None,
                  why_unneeded=UNNEEDED if p.bilateral_upsample else UPSAMPLE_OFF,
                  left_out_as="bilateral_upsample (sky tiles rejected by Hi-stencil)"
                  if p.bilateral_hi_stencil and not p.bilateral_upsample else "")
        if p.bilateral_upsample:
            ao = "bilateral_upsample"
    elif p.bilateral_upsample:
        graph.skip("bilateral_upsample", "the AO is computed at full resolution: nothing to upsample")
    graph.gpu("composite", extras["composite_unmasked"], reads=(ao,),
              kinds={"composite": TARGET},  # the lighting buffer: stays in EDRAM, not resolved
              reject=Rejection(mask, f"composite: {rejected} of {tiles} Hi-stencil tiles", SKY_WHY))
    if p.enabled:
        graph.output("composite")
    else:
        graph.output(why_none="AO is off: no AO work at all")
    images = dict(images)
    if evaluation.pictures():  # (none where no picture is read, or no pixel evaluated)
        images["composite"] = np.where(mask[..., None], images["composite_full"],
                                       get_format("A8R8G8B8").round_trip(gb.albedo))
    return graph, images


def run(p: Params, machine: Machine, level: str, listener=None) -> FrameResult:
    graph, images = frame_graph(p, machine)
    return run_graph(graph, machine, level, asdict(machine_layout(p, machine)), images, listener)


def metric(frame: FrameResult, name: str) -> float:
    if name == "bilateral_ms":
        return sum(frame.pass_ms(p) for p in frame.passes if p.name == "bilateral_upsample")
    return frame.total_ms

