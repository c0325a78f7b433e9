"""The G-buffer a scene renders into, at the storage precision of its targets.

- ``depth_d24``: uint32 (H, W), the D24 code ``round(z_ndc * (2**24 - 1))`` of the nearest
  surface; the depth target is cleared to ``D24_MAX`` and the test is LESS, so a pixel is sky
  exactly when its code is ``D24_MAX`` (a surface at or beyond the far plane is not drawn).
- ``normal_view``: float32 (H, W, 3), the view-space unit normal (x right, y up, z forward, so a
  surface facing the camera has z < 0) as an A8R8G8B8 target stores it: ``n * 0.5 + 0.5`` to
  unorm8, decoded back to ``code / 255 * 2 - 1``. Decoded normals are within 1/255 of unit length
  per component, not renormalised. Sky pixels hold the decoded zero vector (1/255 per component).
- ``albedo``: float32 (H, W, 3) at unorm8; sky pixels hold the scene's sky colour (the clear).
- ``material``: uint8 (H, W) material id; 0 under sky (use ``sky`` to tell them apart).
- ``sky``: bool (H, W), no geometry.
- ``camera``: the ``Camera`` it was rendered with (near, far, fov, aspect, view and projection).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpusim.scene.format import Camera

from gpusim.shader.formats import D24_MAX  # noqa: F401  (re-exported: the depth clear value)


def depth_constants(near: float, far: float) -> tuple[float, float]:
    """``(kZ, kW)`` with ``z_ndc = kW + kZ / view_depth`` and ``view_depth = kZ / (z_ndc - kW)``."""
    return -far * near / (far - near), far / (far - near)


@dataclass(frozen=True, eq=False)
class GBuffer:
    width: int
    height: int
    depth_d24: np.ndarray
    normal_view: np.ndarray
    albedo: np.ndarray
    material: np.ndarray
    sky: np.ndarray
    camera: Camera

    @property
    def kZ(self) -> float:
        return self.camera.kZ

    @property
    def kW(self) -> float:
        return self.camera.kW

    def depth(self) -> np.ndarray:
        """float64 (H, W) post-projection depth z_ndc in [0, 1], decoded from D24 (sky: 1)."""
        return self.depth_d24.astype(np.float64) / D24_MAX

    def view_depth(self) -> np.ndarray:
        """float64 (H, W) linear view depth ``kZ / (z - kW)`` of the stored D24 code (sky: far).

        Evaluated in float64 in the equivalent form ``far near / ((1 - z)(far - near) + near)``,
        with ``1 - z = (D24_MAX - code) / D24_MAX`` exact in the integers: every term is positive,
        so there is no cancellation (``z - kW`` loses ``far / near`` ulps near z = 1) and the
        result is the view depth of the stored code to 2e-16 relative for any near/far. The
        precision is that of D24: one code step is a view-depth step of about
        ``d**2 * (far - near) / (far * near) / (2**24 - 1)`` at depth d, e.g. 6e-5 m at 10 m
        with near 0.1, far 1000; rounding to the nearest code halves that as the error bound.
        """
        near, far = self.camera.near, self.camera.far
        one_minus_z = (D24_MAX - self.depth_d24.astype(np.int64)) / D24_MAX
        return far * near / (one_minus_z * (far - near) + near)

    @classmethod
    def covered(cls, camera: Camera) -> "GBuffer":
        """A G-buffer of ``camera``'s size whose every pixel is covered by geometry (no sky),
        its depth, normals, albedo and material zero: what a fidelity level that evaluates no
        pixel assumes of a scene instead of rasterizing it (``gpusim.draws.evaluation.scene_gbuffer``)."""
        w, h = camera.width, camera.height
        return cls(w, h, np.zeros((h, w), np.uint32), np.zeros((h, w, 3), np.float32),
                   np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.uint8),
                   np.zeros((h, w), bool), camera)

    @property
    def sky_fraction(self) -> float:
        return float(self.sky.mean())

    def material_pixels(self) -> dict[int, int]:
        """Covered (non-sky) pixels per material id present."""
        counts = np.bincount(self.material[~self.sky].ravel(), minlength=256)
        return {int(m): int(c) for m, c in enumerate(counts) if c}

    def stats(self) -> dict:
        return {"width": self.width, "height": self.height, "sky_fraction": self.sky_fraction,
                "sky_pixels": int(self.sky.sum()),
                "pixels_per_material": {str(k): v for k, v in self.material_pixels().items()}}
