"""Free space that the sensor itself occupied at a touch: lower bounds on the object's SDF.

A touch says more than where the surface is: the sensor's rigid body and the part of its skin
that was not pressed in stood where the object is not. A shape that puts a handle, a neck or
a larger body where a sensor stood explains the touched patches as well as the true one and is
told apart by nothing else (docs/results.md, "Placement from touch": a can told 20 % too large
was matched best by a mug whose handle stood in the air). The region used, in the sensor frame
of touchsdf_common.tactip (origin at the skin hemisphere's centre, +z out through the skin):

    G = {x^2 + y^2 <= rho^2, -body_length <= z <= 0}  U  {|p| <= rho, z >= 0},
    rho = min(body radius, skin radius - skin margin),

a cylinder capped by a hemisphere, convex, with the skin shrunk by the deepest press the sensor
can report (the object may stand that far inside the undeformed skin). Any object point lies
outside G, so at a point p of G the object's SDF is at least p's distance to G's boundary.
Units: metres, sensor frame. rclpy-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from touchsdf_common.tactip import TacTipGeometry


@dataclass(frozen=True)
class SensorFreeSpace:
    """Lower-bound samples from each touch's sensor pose (config/recon.yaml
    `sensor_free_space:`)."""

    enabled: bool = True  # since session 22 (recon.yaml)
    samples_per_touch: int = 150  # beside a patch's 500 surface points and their offsets
    # the skin may be pressed in this far at the touch (the tactile image saturates at
    # tactip.yaml max_penetration_m, 5 mm): the free hemisphere is the skin shrunk by it
    skin_margin_m: float = 0.005
    seed: int = 0

    def __post_init__(self) -> None:
        if self.samples_per_touch < 0:
            raise ValueError("sensor_free_space.samples_per_touch must be >= 0")
        if not self.skin_margin_m >= 0:
            raise ValueError("sensor_free_space.skin_margin_m must be >= 0")


def free_radius_m(geometry: TacTipGeometry, skin_margin_m: float) -> float:
    """rho: the radius of the free region G (metres); ValueError when the margin eats the skin."""
    rho = min(geometry.body_radius_m, geometry.skin_radius_m - skin_margin_m)
    if not rho > 0:
        raise ValueError(f"skin margin {skin_margin_m} m leaves no free skin (skin radius "
                         f"{geometry.skin_radius_m} m)")
    return rho


def distance_inside_m(points: np.ndarray, rho: float, body_length_m: float) -> np.ndarray:
    """(N,) distance of sensor-frame points of G to G's boundary (metres; meaningful for
    points of G). Below z = 0 the cylinder's side and back face bound it (the cap continues the
    cylinder, so z = 0 is no boundary); above, the ball of radius rho lies inside G and its
    boundary there is G's."""
    p = np.asarray(points, dtype=np.float64)
    in_body = np.minimum(rho - np.hypot(p[:, 0], p[:, 1]), p[:, 2] + body_length_m)
    in_cap = rho - np.linalg.norm(p, axis=1)
    return np.where(p[:, 2] <= 0, in_body, in_cap)


def sensor_free_samples(geometry: TacTipGeometry, config: SensorFreeSpace,
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``config.samples_per_touch`` points spread uniformly over G (sensor frame, metres) and
    each one's lower bound on the object's SDF there (its distance to G's boundary)."""
    rho = free_radius_m(geometry, config.skin_margin_m)
    length = geometry.body_length_m
    n = config.samples_per_touch
    chosen = np.zeros((0, 3))
    while len(chosen) < n:  # rejection from G's bounding cylinder (accepts >= 85 %)
        k = 2 * (n - len(chosen)) + 8
        radius = rho * np.sqrt(rng.uniform(0, 1, k))
        angle = rng.uniform(0, 2 * np.pi, k)
        z = rng.uniform(-length, rho, k)
        p = np.stack([radius * np.cos(angle), radius * np.sin(angle), z], axis=1)
        chosen = np.concatenate([chosen, p[(z <= 0) | (np.linalg.norm(p, axis=1) <= rho)]])
    chosen = chosen[:n]
    return chosen, distance_inside_m(chosen, rho, length)
