"""A simulated exploration session: one object in the scene, touches numbered as published.

The ROS-free state behind sim_node: which object is loaded (and where its ground-truth mesh lies on
disk for evaluators), the seeded random stream of touch targets, and the touch counter. Keeping it
here lets tests and `reconstruct_object` run exactly what the node runs, without DDS.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from touchsdf_common.image_noise import add_pixel_noise
from touchsdf_common.tactip import TacTipGeometry

from touchsdf_sim.scene import Scene, SceneConfig
from touchsdf_sim.touch import ARM_MODEL_SKIPS, TouchConfig, TouchResult, TouchSampler

#: Arms the node offers by name; the details live in the ArmConfig defaults (xarm6) and here.
ARM_PRESETS: dict[str, dict] = {
    "xarm6": {},
    "kuka_iiwa": {"urdf": "kuka_iiwa/model.urdf", "flange_link": "lbr_iiwa_link_7",
                  "flange_offset_m": 0.045, "base_position_m": (-0.2, 0.0, 0.0),
                  "home_joints_rad": (0.0, 0.5, 0.0, -1.4, 0.0, 1.2, 0.0)},
    "none": None,  # a floating sensor: no IK, whole-surface touches
}


def mesh_cache_dir() -> Path:
    """Where ground-truth meshes are written for ObjectInfo.mesh_uri ($TOUCHSDF_CACHE or ~/.cache)."""
    from touchsdf_common.cache import cache_root

    return cache_root() / "meshes"


@dataclass(frozen=True)
class ObjectPlacement:
    """What ObjectInfo publishes: world = pose * (scale * normalised)."""

    object_id: str
    category: str
    pose: np.ndarray  # 4x4, normalised object frame -> world
    scale: float  # metres per normalised unit
    mesh_path: Path  # ground truth in the normalised frame (OBJ)


#: Placed sizes the simulated arm can work with (bounding-box diagonal, metres).
SCALE_RANGE_M = (0.01, 2.0)


def native_scale(obj) -> float:
    """The object's own bounding-box diagonal as its placed size (metres), range-checked."""
    size = obj.source_diagonal
    low, high = SCALE_RANGE_M
    if size is None or not low <= size <= high:
        raise ValueError(f"{obj.object_id}: its own size ({size}) is not a diagonal of "
                         f"{low}-{high} m; the file is not in metres? give a size in metres")
    return float(size)


def skip_cause(reason: str) -> str:
    """A skip reason without its details and numbers ('only 157 patch ray hits (< 250)' ->
    'only N patch ray hits'): the key skips are counted by."""
    return re.sub(r"\d+(\.\d+)?", "N", reason.split(" (")[0].split(":")[0]).strip()


class SimSession:
    """Scene + touch sampler + seeded target stream + touch numbering."""

    def __init__(self, object_spec: str, *, seed: int = 0, arm: str = "xarm6",
                 accessible_only: bool = True, scale: float | str | None = None,
                 position_xy_m: tuple[float, float] | None = None, yaw_rad: float | None = None,
                 scene_config: SceneConfig | None = None, touch_config: TouchConfig | None = None,
                 geometry: TacTipGeometry | None = None,
                 object_rotation: tuple[str, float] | None = None,
                 image_noise_m: float = 0.0) -> None:
        """``object_rotation`` (axis, degrees): every loaded object is turned that way about its
        normalised frame (objects.rotate_object) before placing, and the placement (ObjectInfo)
        describes the turned mesh - a recon that assumes the canonical pose sees a rotated
        object (pose sensitivity, paper Table 3). ``scale``: metres per normalised unit (the
        placed bounding-box diagonal), None for the scene config's (0.2 m), or "native" for the
        mesh's own size (its file's units taken as metres: YCB and the other registry meshes
        are in metres). ``image_noise_m``: std of the Gaussian noise added to every pixel of
        each published penetration map (touchsdf_common.image_noise); it models the camera
        only: the touch procedure still stops at the true first contact, and the noise stream
        has its own generator, so the touches are the same with and without noise."""
        if arm not in ARM_PRESETS:
            raise ValueError(f"arm {arm!r} is not one of {sorted(ARM_PRESETS)}")
        base = scene_config or SceneConfig.from_yaml()
        preset = ARM_PRESETS[arm]
        changes: dict = {"use_arm": preset is not None}
        if preset:
            changes["arm"] = dataclasses.replace(base.arm, **preset)
        self.native_size = scale == "native"
        if scale is not None and not self.native_size:
            if isinstance(scale, str):
                raise ValueError(f"scale must be a number of metres or 'native', got {scale!r}")
            changes["object_scale"] = float(scale)
        if position_xy_m is not None:
            changes["object_position_m"] = tuple(float(v) for v in position_xy_m)
        if yaw_rad is not None:
            changes["object_yaw_rad"] = float(yaw_rad)
        self.scene_config = dataclasses.replace(base, **changes)
        sampling = "accessible" if accessible_only and preset is not None else "whole_surface"
        self.touch_config = dataclasses.replace(touch_config or TouchConfig.from_yaml(),
                                                sampling=sampling)
        self.geometry = geometry or TacTipGeometry.from_yaml()
        if object_rotation is not None:
            from touchsdf_objects.objects import rotation_matrix

            axis, degrees = object_rotation
            rotation_matrix(axis, float(degrees))  # checks the axis and angle before any load
            object_rotation = (axis, float(degrees))
        self.object_rotation = object_rotation
        self.rng = np.random.default_rng(seed)
        if not (np.isfinite(image_noise_m) and 0 <= image_noise_m <= 0.005):
            raise ValueError(f"image_noise_m must be 0..0.005 metres, got {image_noise_m!r}")
        self.image_noise_m = float(image_noise_m)
        self.noise_rng = np.random.default_rng([seed, 0x6E6F6973])  # "nois": own stream
        self.next_touch_id = 0
        self.scene: Scene | None = None
        self.sampler: TouchSampler | None = None
        self.placement: ObjectPlacement | None = None
        self.load(object_spec)

    def load(self, object_spec: str, scene_config: SceneConfig | None = None,
             native_size: bool | None = None) -> ObjectPlacement:
        """Replace the object (ValueError for a bad spec; the old object stays then).

        ``native_size``: place it at its own size (None: as the session was made)."""
        from touchsdf_objects.objects import load_object, rotate_object, save_obj

        obj = load_object(object_spec)
        if self.object_rotation is not None:
            obj = rotate_object(obj, *self.object_rotation)
        config = scene_config or self.scene_config
        if self.native_size if native_size is None else native_size:
            config = dataclasses.replace(config, object_scale=native_scale(obj))
        scene = Scene(obj.vertices, obj.faces, self.geometry, config, obj.object_id, obj.category)
        sampler = TouchSampler(scene, self.touch_config)
        if self.scene is not None:
            self.scene.close()
        self.scene, self.sampler, self.scene_config = scene, sampler, config
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", obj.object_id)[-80:]
        digest = hashlib.sha1(obj.vertices.tobytes() + obj.faces.tobytes()).hexdigest()[:10]
        mesh_path = mesh_cache_dir() / f"{safe}-{digest}.obj"
        if not mesh_path.is_file():
            save_obj(mesh_path, obj.vertices, obj.faces)  # atomic
        self.placement = ObjectPlacement(obj.object_id, obj.category, scene.object_pose.copy(),
                                         scene.scale, mesh_path)
        return self.placement

    def touch(self, target_point: np.ndarray | None = None,
              target_normal: np.ndarray | None = None) -> TouchResult:
        """One touch (random when no target); successful touches take the next touch id."""
        result = self.sampler.touch(self.rng, target_point, target_normal,
                                    touch_id=self.next_touch_id)
        if result.ok:
            self.next_touch_id += 1
        return self._imaged(result)

    def _imaged(self, result: TouchResult) -> TouchResult:
        """The touch as the sensor's camera sees it: its penetration map with image noise."""
        if not result.ok or self.image_noise_m == 0:
            return result
        noisy = add_pixel_noise(result.penetration_map, self.image_noise_m, self.noise_rng)
        return dataclasses.replace(result, penetration_map=noisy,
                                   intensity=self.geometry.penetration_to_intensity(noisy))

    def wants_random(self) -> bool:
        """Strategy active: is the next touch one of the every-Nth random ones?"""
        every = self.touch_config.active_random_every
        return every > 0 and (self.next_touch_id + 1) % every == 0

    def search_distance(self, surface_std_m: float) -> float:
        """How far beyond a suggested target a guided touch approaches from and presses to:
        3 std of the surface estimate there, within the touch config's bounds (metres)."""
        cfg = self.touch_config
        std = float(surface_std_m) if np.isfinite(surface_std_m) else cfg.guided_max_search_m
        return float(np.clip(3.0 * std, cfg.guided_min_search_m, cfg.guided_max_search_m))

    def touch_suggested(self, points: np.ndarray, normals: np.ndarray, surface_std_m: np.ndarray
                        ) -> tuple[TouchResult | None, dict[str, int]]:
        """Try suggested targets (best first, world frame) until one touch succeeds: at most
        ``guided_max_candidates`` targets and ``guided_max_tries`` presses; (the touch or None,
        skip reasons counted by cause). A target the arm model refuses (below the table, out of
        IK reach) costs no press; one where the true surface is not within the search distance,
        or the contact grazes, is skipped like a random one would be and counts as a try."""
        reasons: dict[str, int] = {}
        cfg = self.touch_config
        presses = 0
        for point, normal, std in list(zip(points, normals, surface_std_m, strict=True)
                                       )[:cfg.guided_max_candidates]:
            result = self.sampler.touch(self.rng, point, normal, touch_id=self.next_touch_id,
                                        search_m=self.search_distance(std))
            if result.ok:
                self.next_touch_id += 1
                return self._imaged(result), reasons
            key = skip_cause(result.skip_reason)
            reasons[key] = reasons.get(key, 0) + 1
            if not result.skip_reason.startswith(ARM_MODEL_SKIPS):
                presses += 1
                if presses >= cfg.guided_max_tries:
                    break
        return None, reasons

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()
