"""What recon is told about an object's placement when it must not be told the truth.

A real deployment knows roughly where the object stands and how big it is, not its exact
bounding box. ``PlacementError`` describes how wrong that knowledge is; ``told_placement``
draws one such wrong placement from a seed (the simulator publishes it on ObjectInfo in
``placement: estimate`` mode, and the evaluation CLIs hand it to recon), keeping the object on
the table: the told centre height follows the told size, as it would for a user who measured
the table, guessed the object's size and pointed at where it stands.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from touchsdf_common.files import atomic_write_json


@dataclass(frozen=True)
class PlacementError:
    """Error of the told placement: POS_M,SCALE_FRAC,YAW_DEG,TILT_DEG."""

    position_m: float = 0.0  # horizontal offset of the told centre, in a random direction
    scale_frac: float = 0.0  # told size = true size * (1 +- scale_frac), random sign
    yaw_deg: float | None = 0.0  # told yaw off by +-yaw_deg; None: any yaw (uniform)
    tilt_deg: float = 0.0  # told orientation tilted by this much about a random horizontal axis

    def __post_init__(self) -> None:
        values = [self.position_m, self.scale_frac, self.tilt_deg]
        if self.yaw_deg is not None:
            values.append(self.yaw_deg)
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise ValueError("placement errors must be finite and >= 0")
        if self.scale_frac >= 1:
            raise ValueError(f"scale error must be < 1 (a fraction), got {self.scale_frac}")
        if self.tilt_deg > 45:
            raise ValueError(f"tilt error must be <= 45 deg, got {self.tilt_deg}")

    @property
    def is_zero(self) -> bool:
        return (self.position_m == 0 and self.scale_frac == 0 and self.yaw_deg == 0
                and self.tilt_deg == 0)

    @staticmethod
    def parse(text: str) -> PlacementError:
        """'0.02,0.2,any,10' -> PlacementError(0.02, 0.2, None, 10); 'none' -> no error."""
        if text.strip().lower() == "none":
            return PlacementError()
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 4:
            raise ValueError(f"bad placement error {text!r} (use POS_M,SCALE_FRAC,YAW_DEG,"
                             "TILT_DEG, e.g. 0.02,0.2,any,10; YAW_DEG may be 'any')")
        try:
            pos, scale, tilt = float(parts[0]), float(parts[1]), float(parts[3])
            yaw = None if parts[2].lower() == "any" else float(parts[2])
        except ValueError:
            raise ValueError(f"bad placement error {text!r}: numbers expected (YAW_DEG may be "
                             "'any')") from None
        return PlacementError(pos, scale, yaw, tilt)

    def label(self) -> str:
        """The text parse() reads back ('none' for no error)."""
        if self.is_zero:
            return "none"
        yaw = "any" if self.yaw_deg is None else f"{self.yaw_deg:g}"
        return f"{self.position_m:g},{self.scale_frac:g},{yaw},{self.tilt_deg:g}"


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def told_placement(pose: np.ndarray, scale: float, error: PlacementError, seed: int,
                   object_id: str, table_z_m: float = 0.0) -> tuple[np.ndarray, float]:
    """A wrong placement (4x4 pose, scale m) drawn from ``seed`` and ``object_id``: what recon
    is told.

    The draw depends on the object as well as the seed, so an evaluation over many objects with
    one seed meets many errors (signs, yaws, directions), not the same one on every object.
    Yaw and tilt turn the told frame about its centre (yaw about the world vertical); the
    horizontal offset moves it along the table; the told centre height keeps the object's
    bottom on the table at the told size. Zero error returns the truth unchanged.
    """
    pose = np.asarray(pose, dtype=np.float64)
    if error.is_zero:
        return pose.copy(), float(scale)
    rng = np.random.default_rng([seed, 0x9A7E, zlib.crc32(object_id.encode())])
    sign = 1.0 if rng.random() < 0.5 else -1.0
    told_scale = float(scale) * (1.0 + sign * error.scale_frac)
    yaw = (rng.uniform(0.0, 2 * math.pi) if error.yaw_deg is None
           else math.radians(error.yaw_deg) * (1.0 if rng.random() < 0.5 else -1.0))
    heading = rng.uniform(0.0, 2 * math.pi)
    tilt_axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    direction = rng.uniform(0.0, 2 * math.pi)
    rot = (_axis_rotation(np.array([0.0, 0.0, 1.0]), yaw)
           @ _axis_rotation(tilt_axis, math.radians(error.tilt_deg)))
    told = np.eye(4)
    told[:3, :3] = rot @ pose[:3, :3]
    told[:3, 3] = pose[:3, 3] + error.position_m * np.array(
        [math.cos(direction), math.sin(direction), 0.0])
    told[2, 3] = table_z_m + (pose[2, 3] - table_z_m) * told_scale / float(scale)
    return told, told_scale


def placement_error_of(estimate_pose: np.ndarray, estimate_scale: float, true_pose: np.ndarray,
                       true_scale: float) -> dict:
    """How far an estimated placement is from the truth: centre offset (mm), size error (%),
    yaw about the world vertical and tilt (deg) of the relative rotation."""
    rel = np.asarray(true_pose)[:3, :3].T @ np.asarray(estimate_pose)[:3, :3]  # in object frame
    world_rel = np.asarray(estimate_pose)[:3, :3] @ np.asarray(true_pose)[:3, :3].T
    yaw = math.degrees(math.atan2(world_rel[1, 0] - world_rel[0, 1],
                                  world_rel[0, 0] + world_rel[1, 1]))
    up = world_rel @ np.array([0.0, 0.0, 1.0])
    tilt = math.degrees(math.acos(float(np.clip(up[2], -1.0, 1.0))))
    angle = math.degrees(math.acos(float(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0))))
    return {
        "placement_position_error_mm": 1000.0 * float(np.linalg.norm(
            np.asarray(estimate_pose)[:3, 3] - np.asarray(true_pose)[:3, 3])),
        "placement_scale_error_pct": 100.0 * (estimate_scale / true_scale - 1.0),
        "placement_yaw_error_deg": abs(yaw),
        "placement_tilt_error_deg": tilt,
        "placement_rotation_error_deg": angle,
    }


def write_truth(path: Path, placement) -> None:
    """The true placement (a SimSession placement: object_id, pose, scale, mesh_path) as JSON,
    for the evaluation only: in ``placement: estimate`` it goes nowhere else."""
    truth = {"object_id": placement.object_id, "pose": placement.pose.tolist(),
             "scale": float(placement.scale), "mesh_uri": placement.mesh_path.as_uri()}
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, truth)
