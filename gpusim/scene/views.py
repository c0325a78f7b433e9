"""Views of a G-buffer: PNG images of each target and a JSON of the camera and coverage stats.

Files are written under a temporary name and renamed, so no half-written file is left behind.
PNGs are 8-bit grey or RGB, written by ``gpusim.png.write_png``.
"""
from __future__ import annotations

import colorsys
import json
from pathlib import Path

import numpy as np

from gpusim.atomic import write_text
from gpusim.png import write_png
from gpusim.scene.format import Scene
from gpusim.scene.gbuffer import GBuffer

TALK_MATERIAL_COLORS = {0: (1.0, 0.0, 0.0), 1: (0.0, 1.0, 0.0), 2: (0.0, 0.0, 1.0)}


def material_palette() -> np.ndarray:
    """(256, 3) float32 colours: the talk's red/green/blue for default, skin and metallic
    (materials 0, 1, 2), then well-separated hues; sky is drawn black, not from the palette."""
    pal = np.empty((256, 3), np.float32)
    for m in range(256):
        pal[m] = TALK_MATERIAL_COLORS.get(m) or colorsys.hsv_to_rgb((0.17 + 0.618034 * m) % 1.0, 0.8, 0.95)
    return pal


def images(gb: GBuffer) -> dict[str, np.ndarray]:
    """The targets as [0, 1] images: linear view depth over its largest non-sky value (sky
    white), the stored normal encoding, albedo, material ids through ``material_palette`` (sky
    black) and the sky mask (sky white)."""
    vd = gb.view_depth()
    top = float(vd[~gb.sky].max()) if (~gb.sky).any() else gb.camera.far
    depth = np.where(gb.sky, 1.0, vd / top)
    mats = material_palette()[gb.material]
    mats[gb.sky] = 0.0
    return {"depth": depth, "normal": gb.normal_view * 0.5 + 0.5, "albedo": gb.albedo,
            "material": mats, "sky": gb.sky.astype(np.float32)}


def write_gbuffer(gb: GBuffer, scene: Scene, out: Path, triangles: int | None = None) -> list[Path]:
    """``<scene>_<target>.png`` for every target and ``<scene>_gbuffer.json``; the paths written."""
    written = []
    for name, img in images(gb).items():
        path = out / f"{scene.name}_{name}.png"
        write_png(path, img)
        written.append(path)
    stats = gb.stats()
    if triangles is not None:
        stats["triangles"] = triangles
    doc = {"scene": scene.summary(), "camera": gb.camera.to_json(), "stats": stats,
           "conventions": {"view_space": "x right, y up, z forward (looks down +z)",
                           "depth": "D24 code round(z * (2**24 - 1)), z = kW + kZ / view_depth",
                           "normal": "view space, A8R8G8B8 n * 0.5 + 0.5"},
           "images": [p.name for p in written]}
    path = out / f"{scene.name}_gbuffer.json"
    write_text(path, json.dumps(doc, indent=1) + "\n")
    return written + [path]
