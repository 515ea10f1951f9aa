"""TacTip sensor geometry: the sensor-model contract shared by the simulator and perception.

Contract (other packages rely on it; numbers live in config/tactip.yaml):

* Sensor frame: origin at the centre of the hemispherical skin (radius R), +z pointing out of
  the skin along the approach direction. Touching a surface point p with outward normal n
  means sensor z = -n, and the undeformed skin tip is at origin + R z.
* The camera inside the sensor is orthographic and looks along +z from the plane z = 0 (the
  hemisphere's base). Pixel (row i, col j), i, j in 0..N-1 for an N x N image, sits at
      x_j = (2 (j + 0.5) / N - 1) R,   y_i = (2 (i + 0.5) / N - 1) R      (metres)
  so the row index grows with +y and the column index with +x.
* Undeformed skin inside the disc x^2 + y^2 <= R^2: z_skin = sqrt(R^2 - x^2 - y^2).
* Penetration map P[i, j] = max(0, z_skin - z_obj) metres (float32, published as 32FC1), where
  z_obj is the nearest object surface hit along +z from the plane z = 0; P = 0 outside the
  disc and where nothing penetrates.
* 8-bit tactile image I = clip(round(255 P / max_penetration_m), 0, 255) as uint8; the mean
  intensity is I.mean() over all N x N pixels, and the sensor is in contact when the mean
  intensity exceeds ``contact_mean_intensity`` (1 by default).
* Back-projection: a contact pixel (P > 0) is the object surface point (x, y, z_skin - P) in
  the sensor frame (the analytic perception baseline).
* Ground-truth local patch: ``num_patch_rays`` rays from the hemisphere centre through points
  of the skin whose (x, y) are spread uniformly over the disc (a sunflower spiral, so that
  density follows image area as the pixels do); hits within the skin (distance < R) form the
  patch, and a touch with fewer than ``min_patch_hits`` hits is skipped.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np

from touchsdf_common.config import from_mapping, load_yaml, shipped_config_path


@dataclass(frozen=True)
class TacTipGeometry:
    """Sizes of the simulated TacTip and the constants of its tactile image (SI units)."""

    skin_radius_m: float = 0.020  # hemisphere radius R (TouchSDF appendix A: 20 mm)
    body_radius_m: float = 0.020  # radius of the cylindrical body behind the skin
    body_length_m: float = 0.070  # flange (mount face) -> hemisphere base plane, along sensor z
    image_size_px: int = 256  # tactile image is image_size_px x image_size_px
    max_penetration_m: float = 0.005  # penetration that maps to intensity 255
    contact_mean_intensity: float = 1.0  # contact when the 8-bit image's mean exceeds this
    num_patch_rays: int = 3600  # rays cast for the ground-truth local patch
    min_patch_hits: int = 250  # fewer hits -> the touch is skipped (grazing contact)

    def __post_init__(self) -> None:
        for name in ("skin_radius_m", "body_radius_m", "body_length_m", "max_penetration_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"TacTipGeometry.{name} must be a positive number, got {value!r}")
        if int(self.image_size_px) != self.image_size_px or self.image_size_px < 2:
            raise ValueError(f"TacTipGeometry.image_size_px must be an integer >= 2, "
                             f"got {self.image_size_px!r}")
        if not self.contact_mean_intensity >= 0:
            raise ValueError("TacTipGeometry.contact_mean_intensity must be >= 0, "
                             f"got {self.contact_mean_intensity!r}")
        if self.num_patch_rays < 1 or not 0 <= self.min_patch_hits <= self.num_patch_rays:
            raise ValueError(f"TacTipGeometry needs num_patch_rays >= 1 and 0 <= min_patch_hits "
                             f"<= num_patch_rays, got {self.num_patch_rays}, "
                             f"{self.min_patch_hits}")

    @staticmethod
    def from_yaml(path: str | os.PathLike | None = None) -> TacTipGeometry:
        """Load from a YAML file (top-level key ``tactip``); None -> the shipped config."""
        path = shipped_config_path("tactip.yaml") if path is None else path
        data = load_yaml(path)
        if "tactip" not in data:
            raise ValueError(f"{path}: missing top-level key 'tactip'")
        return from_mapping(TacTipGeometry, data["tactip"], f"{path}: tactip")

    # --- image plane -------------------------------------------------------------------------
    @property
    def pixel_size_m(self) -> float:
        """Pixel pitch (metres)."""
        return 2.0 * self.skin_radius_m / self.image_size_px

    def pixel_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) sensor-frame coordinates (metres) of the pixel centres, each (N, N) [row, col]."""
        return _grid(float(self.skin_radius_m), int(self.image_size_px))[:2]

    def disc_mask(self) -> np.ndarray:
        """(N, N) bool: pixel centre inside the skin disc."""
        return _grid(float(self.skin_radius_m), int(self.image_size_px))[2]

    def skin_height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Undeformed skin height z_skin(x, y) (metres); 0 outside the disc."""
        r2 = self.skin_radius_m**2 - np.square(x) - np.square(y)
        return np.sqrt(np.clip(r2, 0.0, None))

    def skin_height_map(self) -> np.ndarray:
        """(N, N) z_skin at every pixel centre (metres), cached."""
        return _grid(float(self.skin_radius_m), int(self.image_size_px))[3]

    def lowest_z(self, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Lowest world z (metres) of the sensor's skin hemisphere and body cylinder with the
        hemisphere centre at ``origin`` (..., 3) and sensor +z along the unit ``axis`` (..., 3):
        what must clear the table. The skin dome bulges along +z, so its lowest point is the
        tip's side when +z points down and the base circle's otherwise; the body runs from the
        base plane ``body_length_m`` back along -z."""
        o = np.asarray(origin, dtype=np.float64)
        a = np.asarray(axis, dtype=np.float64)
        side = np.sqrt(np.clip(1.0 - a[..., 2] ** 2, 0.0, None))
        skin = np.where(a[..., 2] <= 0, o[..., 2] - self.skin_radius_m,
                        o[..., 2] - self.skin_radius_m * side)
        back_z = o[..., 2] - self.body_length_m * a[..., 2]
        body = np.minimum(o[..., 2], back_z) - self.body_radius_m * side
        return np.minimum(skin, body)

    def lowest_z_at_contact(self, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """lowest_z of the sensor pressing the surface ``point`` (..., 3) along its outward unit
        ``normal`` (..., 3), the skin tip on the point (sensor z = -n, contract above)."""
        n = np.asarray(normal, dtype=np.float64)
        return self.lowest_z(np.asarray(point, dtype=np.float64) + self.skin_radius_m * n, -n)

    # --- tactile image -----------------------------------------------------------------------
    def _check_map(self, penetration: np.ndarray) -> np.ndarray:
        P = np.asarray(penetration)
        n = self.image_size_px
        if P.shape != (n, n):
            raise ValueError(f"penetration map must have shape ({n}, {n}), got {P.shape}")
        return P

    def penetration_to_intensity(self, penetration: np.ndarray) -> np.ndarray:
        """8-bit tactile image I = clip(round(255 P / max_penetration_m), 0, 255) (uint8)."""
        P = self._check_map(penetration)
        scaled = np.rint(P.astype(np.float64) * (255.0 / self.max_penetration_m))
        return np.clip(scaled, 0, 255).astype(np.uint8)

    def mean_intensity(self, penetration: np.ndarray) -> float:
        """Mean of the 8-bit tactile image over all pixels (the contact criterion's statistic)."""
        return float(self.penetration_to_intensity(penetration).mean())

    def in_contact(self, penetration: np.ndarray) -> bool:
        """True when the mean intensity exceeds contact_mean_intensity."""
        return self.mean_intensity(penetration) > self.contact_mean_intensity

    def backproject(self, penetration: np.ndarray) -> np.ndarray:
        """(K, 3) sensor-frame points (x, y, z_skin - P) of the contact pixels (P > 0), metres.

        Row-major pixel order; this is the analytic perception baseline and the exact inverse of
        the penetration map for a rigid object.
        """
        P = self._check_map(penetration).astype(np.float64)
        x, y, inside, z_skin = _grid(float(self.skin_radius_m), int(self.image_size_px))
        contact = (P > 0.0) & inside
        return np.stack([x[contact], y[contact], z_skin[contact] - P[contact]], axis=1)

    # --- ground-truth patch rays -------------------------------------------------------------
    def patch_ray_directions(self) -> np.ndarray:
        """(num_patch_rays, 3) unit sensor-frame directions from the centre through skin points.

        The skin points' (x, y) follow a sunflower spiral that covers the disc uniformly.
        """
        return _patch_rays(int(self.num_patch_rays))


@functools.lru_cache(maxsize=8)
def _grid(radius: float, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cached (x, y, inside, z_skin) pixel-centre maps; arrays are read-only."""
    centres = (2.0 * (np.arange(size) + 0.5) / size - 1.0) * radius
    y, x = np.meshgrid(centres, centres, indexing="ij")
    r2 = radius * radius - x * x - y * y
    inside = r2 >= 0.0
    z_skin = np.sqrt(np.clip(r2, 0.0, None))
    for a in (x, y, inside, z_skin):
        a.flags.writeable = False
    return x, y, inside, z_skin


@functools.lru_cache(maxsize=4)
def _patch_rays(count: int) -> np.ndarray:
    """Unit directions through a sunflower spiral of ``count`` skin points (read-only)."""
    k = np.arange(count, dtype=np.float64)
    rho = np.sqrt((k + 0.5) / count)  # radius / R, uniform in disc area
    phi = k * np.pi * (3.0 - np.sqrt(5.0))  # golden angle
    d = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.sqrt(1.0 - rho * rho)], axis=1)
    d.flags.writeable = False
    return d
