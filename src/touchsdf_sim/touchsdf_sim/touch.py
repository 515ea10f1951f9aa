"""The touch procedure (TouchSDF appendix C.1): pick a target, approach, press, read, cast rays.

A touch: sample a target point p with outward normal n on the object (whole surface, or only
robot-accessible targets), orient the sensor with z = -n (and a roll about it), start with the
skin tip ``start_clearance_m`` above p, step inwards by ``step_m`` until the mean intensity of
the 8-bit tactile image exceeds the contact threshold, then keep that image and cast the
ground-truth patch rays. Skips (ok=False, with the reason) when the target cannot be reached,
when the sensor overlaps the object or already touches it at the start (the target is not
approachable along its normal), when no contact happens within the press
limit, when the sensor body would collide with the object, or when the patch has fewer than
``min_patch_hits`` hits (a grazing contact).

Speed: moving along the sensor's own z only shifts the sensor-frame depth of every surface,
so one z-buffer rendered at the start pose (with a reach that covers the whole travel) gives
the mean intensity of every step at once; the predicted contact step is then confirmed with
exact renders at the achieved poses (one step back must be out of contact, the step itself in
contact), so the result is the same as rendering every step.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import numpy as np

from touchsdf_common.config import from_mapping, load_yaml, shipped_config_path
from touchsdf_sim.arm import ArmSolution
from touchsdf_sim.scene import Scene

SAMPLING_MODES = ("whole_surface", "accessible")
# skip reasons the arm model gives before any motion (a target's pose against the table and the
# IK): a guided touch refused so costs no press (TouchConfig.guided_max_candidates)
BELOW_TABLE = "sensor would go below the support plane"
OUT_OF_REACH = "unreachable by IK"
ARM_MODEL_SKIPS = (BELOW_TABLE, OUT_OF_REACH)
#: Where exploration touches: random targets (TouchSDF's) or recon's suggestions (active touch).
STRATEGIES = ("random", "active")
ROLL_MODES = ("random", "fixed")


# No scene reaches this far (world metres); a target beyond it is refused before the pose and
# IK arithmetic on it overflows (a finite 1e300 m point did).
TARGET_LIMIT_M = 1000.0


@dataclass(frozen=True)
class TouchConfig:
    """Parameters of the touch procedure (metres, radians)."""

    sampling: str = "accessible"  # "whole_surface" (floating sensor) or "accessible" (arm IK)
    step_m: float = 0.0005  # inward step of the press
    start_clearance_m: float = 0.002  # skin tip above the target at the approach start
    max_press_m: float = 0.006  # deepest tip travel past the target before giving up
    roll: str = "random"  # sensor roll about its axis: "random" (uniform) or "fixed"
    roll_rad: float = 0.0  # roll when roll == "fixed"
    max_target_tries: int = 50  # accessible sampling: candidates tried before giving up
    table_clearance_m: float = 0.001  # accessible: lowest sensor point stays this far above z=0
    reject_body_collision: bool = True  # skip when object vertices lie inside the sensor body
    # Guided touches (a target from a shape estimate, issue #14): the true surface may lie in
    # front of the target (the estimate is too small: the approach starts guided_approach_m
    # out and stops at the first contact, whatever it touches) or behind it, within about the
    # estimate's uncertainty (the press may go that far past it, clipped to [min, max]).
    guided_approach_m: float = 0.04
    guided_min_search_m: float = 0.01
    guided_max_search_m: float = 0.04
    guided_max_tries: int = 16  # suggested targets pressed per touch before a random one
    # suggested targets considered per touch: those the arm model refuses before any motion
    # (below the table, out of IK reach; ARM_MODEL_SKIPS) cost no press and do not count
    # against guided_max_tries (recon cannot see the arm's reach, so its best-ranked targets
    # are often where no touch went because the arm cannot go there; 64 since session 31, 16
    # before: most decisions then ended in a random touch, results.md "Active touch")
    guided_max_candidates: int = 64
    # strategy active: every Nth touch at a random target all the same (0: never). Suggestions
    # lie on the fitted shape; a part it has not grown (a handle) is found only by chance.
    active_random_every: int = 3

    def __post_init__(self) -> None:
        if self.sampling not in SAMPLING_MODES:
            raise ValueError(f"TouchConfig.sampling must be one of {SAMPLING_MODES}, "
                             f"got {self.sampling!r}")
        if self.roll not in ROLL_MODES:
            raise ValueError(f"TouchConfig.roll must be one of {ROLL_MODES}, got {self.roll!r}")
        for name in ("step_m", "start_clearance_m", "max_press_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TouchConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.active_random_every < 0:
            raise ValueError("TouchConfig.active_random_every must be >= 0")
        if self.max_target_tries < 1 or not 1 <= self.guided_max_tries <= \
                self.guided_max_candidates:
            raise ValueError("TouchConfig.max_target_tries must be >= 1 and 1 <= "
                             "guided_max_tries <= guided_max_candidates")
        if not 0 < self.guided_min_search_m <= self.guided_max_search_m or \
                not self.guided_approach_m > 0:
            raise ValueError("TouchConfig needs 0 < guided_min_search_m <= guided_max_search_m "
                             "and guided_approach_m > 0")

    @property
    def num_steps(self) -> int:
        """Number of press steps after the start pose."""
        return int(math.ceil((self.start_clearance_m + self.max_press_m) / self.step_m - 1e-9))

    @staticmethod
    def from_yaml(path: str | os.PathLike | None = None) -> TouchConfig:
        """Read the ``touch`` section of touch.yaml (None -> the shipped config). Keys a file
        does not name keep the shipped values, so a partial file (config/ablations/) is the
        shipped procedure plus what it changes."""
        shipped = shipped_config_path("touch.yaml", "touchsdf_sim")
        values = load_yaml(shipped).get("touch", {}) or {}
        if path is not None:
            values = {**values, **(load_yaml(path).get("touch", {}) or {})}
        return from_mapping(TouchConfig, values, f"{path or shipped}: touch")


@dataclass
class TouchResult:
    """One touch. Poses are 4x4 sensor -> world; arrays in metres (world frame unless noted)."""

    touch_id: int
    ok: bool
    skip_reason: str  # "" when ok
    penetration_map: np.ndarray  # (N, N) float32 metres (zeros when no image was taken)
    intensity: np.ndarray  # (N, N) uint8 tactile image
    mean_intensity: float
    sensor_pose: np.ndarray  # achieved (forward kinematics); NaN when never reached
    commanded_pose: np.ndarray  # what was asked for; NaN when no target was found
    patch_points_world: np.ndarray  # (K, 3) ground-truth local patch
    patch_normals_world: np.ndarray  # (K, 3) unit outward normals from the ray hits
    target_point: np.ndarray  # (3,) sampled surface point
    target_normal: np.ndarray  # (3,) its outward unit normal
    press_depth_m: float = float("nan")  # commanded tip travel past the target at contact
    steps: int = 0  # press steps taken (0 = start pose)
    joint_positions: np.ndarray | None = None  # (DoF,) arm joints at contact, None: floating
    notes: dict = field(default_factory=dict)

    @property
    def num_patch_hits(self) -> int:
        """Number of patch rays that hit the object."""
        return len(self.patch_points_world)

    def patch_in_sensor_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(points, normals) of the patch in the achieved sensor frame."""
        T = self.sensor_pose
        pts = (self.patch_points_world - T[:3, 3]) @ T[:3, :3]
        return pts, self.patch_normals_world @ T[:3, :3]


def sensor_frame(normal: np.ndarray, roll_rad: float) -> np.ndarray:
    """3x3 sensor rotation with z = -normal; x from a fixed world reference, rolled about z."""
    z = -np.asarray(normal, dtype=np.float64)
    z = z / np.linalg.norm(z)
    ref = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x0 = np.cross(ref, z)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    x = c * x0 + s * y0
    return np.stack([x, np.cross(z, x), z], axis=1)


class TouchSampler:
    """Runs touches on one Scene with one TouchConfig (deterministic given the rng)."""

    def __init__(self, scene: Scene, config: TouchConfig | None = None):
        self.scene = scene
        self.config = config or TouchConfig.from_yaml()
        self.geometry = scene.geometry
        if self.config.sampling == "accessible" and scene.arm is None:
            raise ValueError("accessible sampling needs the arm (SceneConfig.use_arm: true)")
        tri = scene.vertices[scene.faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(cross, axis=1)
        good = area2 > 1e-14
        if not good.any():
            raise ValueError("object mesh has no face with non-zero area")
        self._tri = tri[good]
        self._normals = cross[good] / area2[good, None]
        self._cdf = np.cumsum(area2[good])
        self._cdf /= self._cdf[-1]
        self._probe = np.concatenate([scene.vertices, tri.mean(axis=1)])  # body-collision probes

    # --- targets -----------------------------------------------------------------------------
    def sample_surface(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Area-uniform random surface point and its outward face normal."""
        f = int(np.searchsorted(self._cdf, rng.random(), side="right"))
        f = min(f, len(self._cdf) - 1)
        r1, r2 = rng.random(2)
        s = math.sqrt(r1)
        a, b, c = self._tri[f]
        point = (1.0 - s) * a + s * (1.0 - r2) * b + s * r2 * c
        return point, self._normals[f].copy()

    def lowest_sensor_z(self, pose: np.ndarray) -> float:
        """Lowest world z of the sensor (skin hemisphere and body cylinder) at ``pose``."""
        return float(self.geometry.lowest_z(pose[:3, 3], pose[:3, 2]))

    def pose_for(self, point: np.ndarray, normal: np.ndarray, roll: float, tip_offset_m: float
                 ) -> np.ndarray:
        """Commanded sensor pose with the skin tip ``tip_offset_m`` outside ``point`` along n."""
        T = np.eye(4)
        T[:3, :3] = sensor_frame(normal, roll)
        T[:3, 3] = point + normal * (self.geometry.skin_radius_m + tip_offset_m)
        return T

    def _accessible(self, point: np.ndarray, normal: np.ndarray, roll: float,
                    cfg: TouchConfig | None = None) -> str:
        """"" when the target can be touched by the arm from above the table, else why not."""
        cfg = cfg or self.config
        for offset in (cfg.start_clearance_m, 0.0):
            if self.lowest_sensor_z(self.pose_for(point, normal, roll, offset)) < \
                    cfg.table_clearance_m:
                return BELOW_TABLE
        sol = self.scene.arm.solve(self.pose_for(point, normal, roll, 0.0))
        if not sol.reachable:
            return (f"{OUT_OF_REACH} (error {sol.position_error_m * 1e3:.2f} mm, "
                    f"{math.degrees(sol.rotation_error_rad):.2f} deg)")
        return ""

    def _roll(self, rng: np.random.Generator | None) -> float:
        if self.config.roll == "random" and rng is not None:
            return float(rng.uniform(0.0, 2.0 * math.pi))
        return self.config.roll_rad

    # --- the procedure -----------------------------------------------------------------------
    def touch(
        self,
        rng: np.random.Generator | None = None,
        target_point: np.ndarray | None = None,
        target_normal: np.ndarray | None = None,
        touch_id: int = 0,
        roll_rad: float | None = None,
        search_m: float | None = None,
    ) -> TouchResult:
        """One touch: at a random target drawn from ``rng`` or at the given point and normal.

        ``search_m`` (a given target only): the target is an estimate, a guided touch. The
        approach starts ``guided_approach_m`` outside it (a surface in front of the estimate
        is met on the way in) and the press may go ``search_m`` past it (at least the
        configured press)."""
        cfg = self.config
        if search_m is not None and target_point is not None:
            if not (math.isfinite(search_m) and search_m > 0):
                raise ValueError(f"search_m must be finite and > 0, got {search_m}")
            cfg = dataclasses.replace(
                cfg, start_clearance_m=max(cfg.start_clearance_m, cfg.guided_approach_m),
                max_press_m=max(cfg.max_press_m, search_m))
        if target_point is None:
            if rng is None:
                raise ValueError("touch() needs an rng or a target_point and target_normal")
            roll = self._roll(rng) if roll_rad is None else float(roll_rad)
            point, normal, reason = self._sample_target(rng, roll)
            if reason:
                return self._skip(touch_id, reason, point, normal)
        else:
            point = np.asarray(target_point, dtype=np.float64).reshape(3)
            if target_normal is None:
                raise ValueError("target_normal is required with target_point")
            normal = np.asarray(target_normal, dtype=np.float64).reshape(3)
            largest = np.abs(normal).max()
            if np.isfinite(largest) and largest > 0:
                normal = normal / largest  # the direction, without overflow in the norm
            norm = np.linalg.norm(normal) if largest > 1e-9 else 0.0
            if not (np.all(np.isfinite(point)) and np.isfinite(norm) and norm > 1e-9):
                raise ValueError("target point/normal must be finite and the normal non-zero")
            if np.abs(point).max() > TARGET_LIMIT_M:
                raise ValueError(f"target point {point.tolist()} lies beyond "
                                 f"{TARGET_LIMIT_M:g} m of the world origin (metres expected)")
            normal = normal / norm
            roll = self._roll(rng) if roll_rad is None else float(roll_rad)
            if cfg.sampling == "accessible":
                if search_m is not None:  # the longest standoff the arm can start from
                    cfg = self._guided_standoff(point, normal, roll, cfg)
                # the check a random target passes before it is pressed (table, then IK)
                why = self._accessible(point, normal, roll, cfg)
                if why:
                    return self._skip(touch_id, why, point, normal)
        return self._press(touch_id, point, normal, roll, cfg)

    def _guided_standoff(self, point: np.ndarray, normal: np.ndarray, roll: float,
                         cfg: TouchConfig) -> TouchConfig:
        """cfg with the start clearance halved (at most twice, not below the configured one)
        until the arm reaches the start pose: a far start is often out of reach sideways."""
        clearance = cfg.start_clearance_m
        for _ in range(3):
            if clearance <= self.config.start_clearance_m or self.scene.arm.solve(
                    self.pose_for(point, normal, roll, clearance)).reachable:
                break
            clearance = max(self.config.start_clearance_m, clearance / 2)
        return dataclasses.replace(cfg, start_clearance_m=clearance)

    def _sample_target(self, rng: np.random.Generator, roll: float
                       ) -> tuple[np.ndarray, np.ndarray, str]:
        if self.config.sampling == "whole_surface":
            point, normal = self.sample_surface(rng)
            return point, normal, ""
        reasons: dict[str, int] = {}
        point = normal = np.full(3, np.nan)
        for _ in range(self.config.max_target_tries):
            point, normal = self.sample_surface(rng)
            why = self._accessible(point, normal, roll)
            if not why:
                return point, normal, ""
            key = why.split(" (")[0]
            reasons[key] = reasons.get(key, 0) + 1
        summary = ", ".join(f"{k}: {v}" for k, v in sorted(reasons.items()))
        return point, normal, (f"no accessible target in {self.config.max_target_tries} tries "
                               f"({summary})")

    def _skip(self, touch_id: int, reason: str, point: np.ndarray, normal: np.ndarray,
              commanded: np.ndarray | None = None, achieved: np.ndarray | None = None,
              penetration: np.ndarray | None = None, **extra) -> TouchResult:
        n = self.geometry.image_size_px
        P = np.zeros((n, n), np.float32) if penetration is None else penetration
        nan = np.full((4, 4), np.nan)
        return TouchResult(
            touch_id=touch_id, ok=False, skip_reason=reason, penetration_map=P,
            intensity=self.geometry.penetration_to_intensity(P),
            mean_intensity=self.geometry.mean_intensity(P),
            sensor_pose=nan if achieved is None else achieved,
            commanded_pose=nan if commanded is None else commanded,
            patch_points_world=np.zeros((0, 3)), patch_normals_world=np.zeros((0, 3)),
            target_point=point, target_normal=normal, **extra)

    def _press(self, touch_id: int, point: np.ndarray, normal: np.ndarray, roll: float,
               cfg: TouchConfig | None = None) -> TouchResult:
        cfg = cfg or self.config
        g, scene = self.geometry, self.scene
        K = cfg.num_steps
        commanded = [self.pose_for(point, normal, roll, cfg.start_clearance_m - k * cfg.step_m)
                     for k in range(K + 1)]
        arm = scene.arm if cfg.sampling == "accessible" else None
        start_seed: np.ndarray | None = None
        cache: dict[int, tuple[np.ndarray, np.ndarray, ArmSolution | None]] = {}

        def reach(k: int) -> tuple[np.ndarray, ArmSolution | None]:
            if arm is None:
                return commanded[k], None
            sol = arm.solve(commanded[k], seed=start_seed)
            return sol.sensor_pose, sol

        def image(k: int) -> tuple[np.ndarray, np.ndarray, ArmSolution | None]:
            if k not in cache:
                pose, sol = reach(k)
                cache[k] = (scene.render(pose), pose, sol)
            return cache[k]

        def unreachable(k: int, sol: ArmSolution) -> TouchResult:
            return self._skip(
                touch_id, f"unreachable at press step {k} (IK error "
                f"{sol.position_error_m * 1e3:.2f} mm, {math.degrees(sol.rotation_error_rad):.2f}"
                f" deg)", point, normal, commanded[k], sol.sensor_pose)

        pose0, sol0 = reach(0)
        if sol0 is not None:
            if not sol0.reachable:
                return unreachable(0, sol0)
            start_seed = sol0.joints_rad
        # predicted mean intensity of every step from one z-buffer at the start pose
        travel = cfg.start_clearance_m + cfg.max_press_m
        depth, inside = scene.renderer.depth_and_backfaces(
            pose0, reach_m=g.skin_radius_m + travel + cfg.step_m)
        if inside.any():
            P0, T0, _ = image(0)
            return self._skip(touch_id, "sensor overlaps the object at the approach start "
                              "(part of the skin's base lies inside it)", point, normal,
                              commanded[0], T0, P0)
        contact = scene.renderer.first_contact_step(depth, cfg.step_m, K)
        if contact == 0 or (contact is None and g.in_contact(image(0)[0])):
            P0, T0, _ = image(0)
            return self._skip(touch_id, "already in contact at the approach start (the target "
                              "is not approachable along its normal)", point, normal,
                              commanded[0], T0, P0)
        if contact is None:
            contact = K
        # confirm with exact renders at the achieved poses
        while True:
            P, T, sol = image(contact)
            if sol is not None and not sol.reachable:
                return unreachable(contact, sol)
            if g.in_contact(P):
                if contact > 1 and g.in_contact(image(contact - 1)[0]):
                    contact -= 1
                    continue
                break
            if contact >= K:
                return self._skip(touch_id, f"no contact within {cfg.max_press_m * 1e3:.1f} mm "
                                  "of press past the target", point, normal, commanded[K], T, P)
            contact += 1
        P, T, sol = image(contact)
        extra = dict(press_depth_m=contact * cfg.step_m - cfg.start_clearance_m, steps=contact,
                     joint_positions=None if sol is None else sol.joints_rad)
        if cfg.reject_body_collision and self._body_collides(T):
            return self._skip(touch_id, "sensor body would collide with the object", point,
                              normal, commanded[contact], T, P, **extra)
        points, normals = scene.cast_patch_rays(T)
        if len(points) < g.min_patch_hits:
            result = self._skip(touch_id, f"only {len(points)} patch ray hits (< "
                                f"{g.min_patch_hits}): grazing contact", point, normal,
                                commanded[contact], T, P, **extra)
            result.patch_points_world, result.patch_normals_world = points, normals
            return result
        return TouchResult(
            touch_id=touch_id, ok=True, skip_reason="", penetration_map=P,
            intensity=g.penetration_to_intensity(P), mean_intensity=g.mean_intensity(P),
            sensor_pose=T, commanded_pose=commanded[contact], patch_points_world=points,
            patch_normals_world=normals, target_point=point, target_normal=normal, **extra)

    def _body_collides(self, pose: np.ndarray) -> bool:
        """Any object vertex or face centroid inside the sensor's body cylinder (behind z=0)."""
        g = self.geometry
        q = (self._probe - pose[:3, 3]) @ pose[:3, :3]
        inside = (q[:, 2] <= 0.0) & (q[:, 2] >= -g.body_length_m)
        inside &= q[:, 0] ** 2 + q[:, 1] ** 2 <= g.body_radius_m**2
        return bool(inside.any())
