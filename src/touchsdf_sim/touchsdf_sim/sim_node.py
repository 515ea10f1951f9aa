"""sim_node: the simulated arm + TacTip publishing what a real tactile driver would.

Publishes `tactile` (TactileContact per completed touch), `tactile/image` (the penetration map for
viewers), `object` (ObjectInfo, latched) and /diagnostics. With `output: driver` it publishes
instead only what a real sensor driver and arm would: an image stream on `tactile/raw` and the
sensor pose on `tactile/pose` (sensor-data QoS), a few frames per touch and one after release,
for tactile_bridge to turn into touches. Services `touch` and `load_object`. With
num_touches > 0 it explores by itself at rate_hz until that many touches succeeded: at random
targets (`strategy: random`, TouchSDF's), or (`strategy: active`) at the targets recon suggests
on `suggest_touch` from its fit of every touch so far, tried best first, falling back to a
random target (and saying why) when none works or no suggestion comes in time. The exploration
never blocks on recon: a timer tick sends the request, later ticks collect the answer.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from touchsdf_msgs_py import array_to_image, matrix_to_pose, pose_to_matrix
from touchsdf_msgs_py import topics as contract
from touchsdf_msgs_py.node_health import NodeHealth
from touchsdf_msgs_py.node_main import spin_node
from touchsdf_msgs_py.params import descriptor
from touchsdf_objects.objects import with_up_axis

from touchsdf_msgs.msg import ObjectInfo, TactileContact
from touchsdf_msgs.srv import LoadObject, SuggestTouch, Touch
from touchsdf_sim.object_args import up_axis_parameter
from touchsdf_sim.placement_prior import PlacementError, told_placement, write_truth
from touchsdf_sim.session import ARM_PRESETS, SCALE_RANGE_M, SimSession
from touchsdf_sim.suggestion_wait import SuggestionWait, suggested_targets
from touchsdf_sim.touch import STRATEGIES

TABLE_Z_M = 0.0  # the scene's table plane (scene.py)
OUTPUTS = ("contact", "driver")
DRIVER_ENCODINGS = ("32FC1", "mono8")


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_node")
        p = self.declare_parameter
        p("object", "mug:1003", descriptor(
            "object spec: category:instance (mug:1003), pybullet:duck, shapenet:<dir>, mesh path",
            read_only=True))
        up_axis = descriptor(
            "up axis of mesh files: '' (the source's own: Z for files, REP-103), 'y' or 'z'; "
            "applies to `object` and to load_object requests (a bare `-p up_axis:=y` arrives "
            "as the YAML boolean true and is taken as 'y')", read_only=True)
        up_axis.dynamic_typing = True
        p("up_axis", "", up_axis)
        p("scale", 0.2, descriptor("metres per normalised unit (bbox diagonal in m)",
                                    lo=SCALE_RANGE_M[0], hi=SCALE_RANGE_M[1], read_only=True))
        p("native_size", False, descriptor(
            "place objects at their own size (the mesh file's units as metres) instead of "
            "`scale`", read_only=True))
        p("object_x", 0.40, descriptor("object bbox centre x on the table, m", lo=-2.0, hi=2.0,
                                        read_only=True))
        p("object_y", 0.0, descriptor("object bbox centre y on the table, m", lo=-2.0, hi=2.0,
                                       read_only=True))
        p("object_yaw", 0.0, descriptor("object rotation about world z, rad", lo=-math.pi,
                                         hi=math.pi, read_only=True))
        p("arm", "xarm6", descriptor(f"arm carrying the sensor: {', '.join(ARM_PRESETS)}",
                                      read_only=True))
        p("accessible_only", True, descriptor(
            "touch only where the arm reaches from above the table (false: whole surface)",
            read_only=True))
        p("seed", 0, descriptor("seed of the touch target stream", lo=0, hi=2**31 - 1,
                                 integer=True, read_only=True))
        p("num_touches", 20, descriptor(
            "successful touches to explore by itself (0: only on the touch service)", lo=0,
            hi=100000, integer=True))
        p("rate_hz", 2.0, descriptor("exploration rate, touches per second", lo=0.01, hi=1000.0))
        p("max_attempts_per_touch", 10, descriptor(
            "exploration gives up after num_touches * this many attempts", lo=1, hi=1000,
            integer=True))
        p("wait_for_subscribers", 0, descriptor(
            "exploration starts once `tactile` has this many subscribers (late joiners of a "
            "volatile topic miss earlier touches)", lo=0, hi=100, integer=True))
        p("frame_id", "world", descriptor("frame of every published pose", read_only=True))
        p("placement", "known", descriptor(
            "what ObjectInfo says: known (the true placement and ground truth) or estimate "
            "(only a prior with placement_error, no ground truth: recon must estimate; the "
            "truth goes to truth_file alone)", read_only=True))
        p("placement_error", "0.02,0.2,any,0", descriptor(
            "placement estimate: error of the published prior, POS_M,SCALE_FRAC,YAW_DEG,"
            "TILT_DEG (YAW_DEG may be 'any'), drawn from `seed` per object", read_only=True))
        p("truth_file", "", descriptor(
            "placement estimate: JSON file the true placement and ground-truth mesh are "
            "written to for evaluation ('' = nowhere)", read_only=True))
        p("strategy", "random", descriptor(
            "exploration targets: random (TouchSDF's) or active (recon's suggest_touch service: "
            "where its shape is least certain; random when none works)", read_only=True))
        p("suggest_timeout_s", 20.0, descriptor(
            "active: wait this long for a suggestion from the fit of every touch so far before "
            "touching at random (recon fits, meshes and ranks in a few seconds on a CPU with "
            "bf16 units, 15-50 s without: raise it there)", lo=0.0, hi=600.0))
        p("publish_image", True, descriptor("also publish tactile/image for viewers"))
        p("output", "contact", descriptor(
            "contact: TactileContact on `tactile` (the contract); driver: only what a real "
            "driver would, Image on `tactile/raw` + PoseStamped on `tactile/pose` (sensor-data "
            "QoS), for tactile_bridge", read_only=True))
        p("driver_encoding", "32FC1", descriptor(
            "output driver: 32FC1 (penetration metres) or mono8 (the 8-bit tactile image, "
            "255 = max_penetration_m)", read_only=True))
        p("driver_frames", 3, descriptor(
            "output driver: frames streamed per touch while pressed (at driver_rate_hz), then "
            "one after release", lo=1, hi=100, integer=True, read_only=True))
        p("driver_rate_hz", 30.0, descriptor("output driver: frame rate of the stream (stamps)",
                                              lo=1.0, hi=1000.0, read_only=True))
        p("image_noise_m", 0.0, descriptor(
            "std of the Gaussian noise on every pixel of the published penetration maps, "
            "metres (0: clean; real depth-style sensors: ~0.05-0.3 mm)", lo=0.0, hi=0.005,
            read_only=True))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        g = self.get_parameter
        self.frame_id = g("frame_id").value
        self.health = NodeHealth(self, "touchsdf_sim")
        self.up_axis = up_axis_parameter(g("up_axis").value)
        self.placement_mode = g("placement").value
        if self.placement_mode not in ("known", "estimate"):
            raise ValueError(f"parameter placement must be 'known' or 'estimate', got "
                             f"{self.placement_mode!r}")
        self.placement_error = PlacementError.parse(g("placement_error").value)
        self.strategy = g("strategy").value
        if self.strategy not in STRATEGIES:
            raise ValueError(f"parameter strategy must be one of {STRATEGIES}, got "
                             f"{self.strategy!r}")
        self.output = g("output").value
        if self.output not in OUTPUTS:
            raise ValueError(f"parameter output must be one of {OUTPUTS}, got {self.output!r}")
        self.driver_encoding = g("driver_encoding").value
        if self.driver_encoding not in DRIVER_ENCODINGS:
            raise ValueError(f"parameter driver_encoding must be one of {DRIVER_ENCODINGS}, got "
                             f"{self.driver_encoding!r}")
        self.session = SimSession(
            with_up_axis(g("object").value, self.up_axis), seed=g("seed").value,
            arm=g("arm").value, accessible_only=g("accessible_only").value,
            scale="native" if g("native_size").value else g("scale").value,
            position_xy_m=(g("object_x").value, g("object_y").value),
            yaw_rad=g("object_yaw").value, image_noise_m=g("image_noise_m").value)

        if self.output == "driver":
            self.raw_pub = self.create_publisher(Image, contract.TACTILE_RAW, contract.DRIVER_QOS)
            self.pose_pub = self.create_publisher(PoseStamped, contract.TACTILE_POSE,
                                                  contract.DRIVER_QOS)
            self.contact_pub = self.raw_pub  # what wait_for_subscribers counts
        else:
            self.contact_pub = self.create_publisher(TactileContact, contract.TACTILE,
                                                     contract.TACTILE_QOS)
        self.image_pub = self.create_publisher(Image, contract.TACTILE_IMAGE,
                                               contract.TACTILE_IMAGE_QOS)
        self.object_pub = self.create_publisher(ObjectInfo, contract.OBJECT, contract.OBJECT_QOS)
        # PyBullet is single-threaded: every callback that touches the scene shares one group.
        scene_group = MutuallyExclusiveCallbackGroup()
        self.create_service(Touch, "touch", self._on_touch, callback_group=scene_group)
        self.create_service(LoadObject, "load_object", self._on_load_object,
                            callback_group=scene_group)
        self.explore_timer = self.create_timer(1.0 / g("rate_hz").value, self._explore,
                                               callback_group=scene_group)
        self.create_timer(1.0, self.health.publish_diagnostics)
        self.suggest_client = self.create_client(
            SuggestTouch, contract.SUGGEST_TOUCH, callback_group=MutuallyExclusiveCallbackGroup())
        self.suggestion_wait = SuggestionWait()  # active strategy: recon's answer in flight
        self.attempts = 0
        self.exploration_done = False
        self._publish_object()
        self.get_logger().info(
            f"object {self.session.placement.object_id} at scale {self.session.placement.scale} "
            f"(ground truth {self.session.placement.mesh_path}); exploring "
            f"{g('num_touches').value} touches at {g('rate_hz').value} Hz, strategy "
            f"{self.strategy}")

    # ------------------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        for param in params:
            if param.name == "rate_hz" and hasattr(self, "explore_timer"):
                self.explore_timer.timer_period_ns = int(1e9 / param.value)
            if param.name == "num_touches":
                self.exploration_done = False
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------------------ publishing
    def _object_info(self) -> ObjectInfo:
        """ObjectInfo of the loaded object: the truth, or (placement estimate) a prior only."""
        placement = self.session.placement
        pose, scale, uri = placement.pose, float(placement.scale), placement.mesh_path.as_uri()
        if self.placement_mode == "estimate":
            pose, scale = told_placement(pose, scale, self.placement_error,
                                         self.get_parameter("seed").value, placement.object_id,
                                         TABLE_Z_M)
            uri = ""
            if self.get_parameter("truth_file").value:
                write_truth(Path(self.get_parameter("truth_file").value), placement)
        msg = ObjectInfo(object_id=placement.object_id, category=placement.category,
                         scale=float(scale), mesh_uri=uri, pose=matrix_to_pose(pose))
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        return msg

    def _publish_object(self) -> None:
        self.object_pub.publish(self._object_info())

    def _publish_touch(self, result) -> TactileContact:
        stamp = self.get_clock().now().to_msg()
        msg = TactileContact(touch_id=result.touch_id, object_id=self.session.placement.object_id,
                             mean_intensity=float(result.mean_intensity), in_contact=True)
        msg.header.frame_id = self.frame_id
        msg.header.stamp = stamp
        msg.image = array_to_image(result.penetration_map.astype(np.float32))
        msg.image.header = msg.header
        msg.sensor_pose = matrix_to_pose(result.sensor_pose)
        if self.output == "driver":
            self._publish_driver_frames(result)
            self.health.count("published")
            return msg  # the touch service's answer; nothing goes on `tactile`
        self.contact_pub.publish(msg)
        if self.get_parameter("publish_image").value:
            self.image_pub.publish(msg.image)
        self.health.count("published")
        return msg

    def _publish_driver_frames(self, result) -> None:
        """The touch as a driver streams it: pose + image per frame while pressed, then one
        frame after release (the skin back at rest), 1/driver_rate_hz apart in stamp and in
        time (a burst of 256 KB best-effort images overflows a socket buffer and is lost)."""
        from touchsdf_common.image_noise import add_pixel_noise

        g = self.get_parameter
        period = Duration(seconds=1.0 / g("driver_rate_hz").value)
        stamp = self.get_clock().now()
        pressed = result.penetration_map.astype(np.float32)
        released = add_pixel_noise(np.zeros_like(pressed), self.session.image_noise_m,
                                   self.session.noise_rng)
        frames = [pressed] * g("driver_frames").value + [released]
        pose = matrix_to_pose(result.sensor_pose)
        for k, penetration in enumerate(frames):
            if k:
                time.sleep(period.nanoseconds * 1e-9)
            header = Header()
            header.frame_id = self.frame_id
            header.stamp = (stamp + Duration(nanoseconds=k * period.nanoseconds)).to_msg()
            self.pose_pub.publish(PoseStamped(header=header, pose=pose))
            if self.driver_encoding == "mono8":
                image = array_to_image(self.session.geometry.penetration_to_intensity(penetration))
            else:
                image = array_to_image(penetration)
            image.header = header
            self.raw_pub.publish(image)
        self.health.count("driver_frames", len(frames))

    def _run_touch(self, point=None, normal=None):
        started = time.perf_counter()
        result = self.session.touch(point, normal)
        self.health.gauge("touch_time_s", time.perf_counter() - started)
        self.health.count("attempts")
        if not result.ok:
            self.health.count("skipped")
            self.get_logger().info(f"touch skipped: {result.skip_reason}")
            return result, None
        return result, self._publish_touch(result)

    # ------------------------------------------------------------------------------ callbacks
    def _explore(self) -> None:
        target = self.get_parameter("num_touches").value
        if self.exploration_done or self.session.next_touch_id >= target:
            if not self.exploration_done and target:
                self.get_logger().info(f"exploration done: {self.session.next_touch_id} touches")
            self.exploration_done = True
            return
        if self.contact_pub.get_subscription_count() < self.get_parameter(
                "wait_for_subscribers").value:
            return
        limit = target * self.get_parameter("max_attempts_per_touch").value
        if self.attempts >= limit:
            self.get_logger().error(
                f"exploration stopped: {self.session.next_touch_id}/{target} touches succeeded "
                f"in {self.attempts} attempts (see the skip reasons above)")
            self.exploration_done = True
            return
        planned_random = self.strategy == "active" and self.session.wants_random()
        if self.strategy == "active" and self.session.next_touch_id > 0 and not planned_random:
            result, msg = self._active_touch()
            if result is None:
                return  # a suggestion is on its way
        else:
            self.attempts += 1
            result, msg = self._run_touch()
            if planned_random and msg is not None:  # touch.active_random_every
                self.health.count("active_planned_random")
        if msg is not None:
            self.get_logger().info(
                f"touch {result.touch_id}: {result.num_patch_hits} patch rays hit, mean "
                f"intensity {result.mean_intensity:.2f}")

    def _active_touch(self):
        """One step of the active exploration: (None, None) while waiting for recon's
        suggestion, else the touch made (at a suggested target, or a random one)."""
        timeout_s = self.get_parameter("suggest_timeout_s").value
        step = self.suggestion_wait.step(
            time.monotonic(), timeout_s, self.suggest_client.service_is_ready(),
            lambda: self.suggest_client.call_async(SuggestTouch.Request(
                max_candidates=self.session.touch_config.guided_max_candidates,
                min_touches=self.session.next_touch_id)))
        if step.kind == "wait":
            return None, None
        if step.kind == "answer":
            return self._touch_suggested(step.response)
        self.get_logger().warning(f"active: no suggestion in {timeout_s:.0f} s ({step.why}); "
                                  "touching at random")
        self.attempts += 1
        return self._fallback_touch()

    def _fallback_touch(self):
        """A random touch instead of a suggested one; counted only when it is published (a
        fallback that misses is retried, and counting it too would count touches twice)."""
        result, msg = self._run_touch()
        if msg is not None:
            self.health.count("active_fallback_random")
        return result, msg

    def _touch_suggested(self, response: SuggestTouch.Response):
        """Try recon's candidates best first; random when none of them works."""
        targets = suggested_targets(response.points, response.normals, response.surface_std)
        count = len(response.points)
        if targets is None:
            self.health.reject("bad_suggestion", "suggest_touch answered with empty, mismatched "
                               "or non-finite candidates")
            reasons = {"bad suggestion": 1}
            result = None
        else:
            started = time.perf_counter()
            try:
                result, reasons = self.session.touch_suggested(*targets)
            except ValueError as err:  # a target the session refuses (e.g. |normal| overflows)
                self.health.reject("bad_suggestion", str(err))
                result, reasons = None, {"bad suggestion": 1}
            self.health.gauge("touch_time_s", time.perf_counter() - started)
        self.attempts += 1
        self.health.count("attempts")
        if result is not None:
            self.health.count("active_touches")
            return result, self._publish_touch(result)
        self.get_logger().info(f"active: none of {count} suggested targets worked "
                               f"({', '.join(f'{k}: {v}' for k, v in reasons.items())}); "
                               "touching at random")
        return self._fallback_touch()

    def _on_touch(self, request: Touch.Request, response: Touch.Response) -> Touch.Response:
        point = normal = None
        if not request.random:
            point = np.array([request.target_point.x, request.target_point.y,
                              request.target_point.z])
            normal = np.array([request.target_normal.x, request.target_normal.y,
                               request.target_normal.z])
            if not (np.isfinite(point).all() and np.isfinite(normal).all()
                    and np.abs(normal).max() > 1e-9):  # not the norm: it overflows
                response.success = False
                response.message = "target_point/target_normal must be finite, normal non-zero"
                self.health.reject("bad_touch_request", response.message)
                return response
        try:
            result, msg = self._run_touch(point, normal)
        except ValueError as err:  # e.g. |normal| overflows: the session refuses the target
            response.success, response.message = False, str(err)
            self.health.reject("bad_touch_request", response.message)
            return response
        response.success = msg is not None
        response.message = (f"touch {result.touch_id}: {result.num_patch_hits} patch hits"
                            if msg is not None else result.skip_reason)
        if msg is not None:
            response.contact = msg
        return response

    def stop(self) -> None:
        """Disconnect the PyBullet client (spin_node calls this on shutdown)."""
        self.session.close()

    def _on_load_object(self, request: LoadObject.Request,
                        response: LoadObject.Response) -> LoadObject.Response:
        config = self.session.scene_config
        import dataclasses

        def refuse(message: str) -> LoadObject.Response:  # counted per cause in /diagnostics
            response.success, response.message = False, message
            self.health.reject("bad_load_request", message)
            return response

        g = self.get_parameter  # defaults are the node's parameters, not the last load's
        changes = {"object_scale": float(g("scale").value),
                   "object_position_m": (float(g("object_x").value), float(g("object_y").value)),
                   "object_yaw_rad": float(g("object_yaw").value)}
        low, high = SCALE_RANGE_M
        if not (request.scale <= 0 or low <= request.scale <= high):  # NaN too; as `scale`
            return refuse(f"scale {request.scale} is outside {low}..{high} m (<= 0 keeps the "
                          "node's)")
        if request.scale > 0:
            changes["object_scale"] = float(request.scale)
        if not request.use_default_pose:
            try:
                pose = pose_to_matrix(request.pose)
            except ValueError as err:
                return refuse(f"bad pose: {err}")
            # Objects stand upright on the table: only x, y and a yaw about z are free.
            R = pose[:3, :3]
            from touchsdf_objects.objects import y_up_to_z_up

            yaw_part = R @ y_up_to_z_up().T
            if abs(yaw_part[2, 2] - 1.0) > 1e-6:
                return refuse("pose must keep the object upright (rotation = yaw about z "
                              "times the +Y-up to +Z-up turn); place it on the table")
            if not (abs(pose[0, 3]) <= 2.0 and abs(pose[1, 3]) <= 2.0):  # as object_x/object_y
                return refuse(f"position x {pose[0, 3]}, y {pose[1, 3]} is outside -2..2 m")
            changes["object_position_m"] = (float(pose[0, 3]), float(pose[1, 3]))
            changes["object_yaw_rad"] = float(math.atan2(yaw_part[1, 0], yaw_part[0, 0]))
        try:
            spec = with_up_axis(request.object_spec, self.up_axis)
            placement = self.session.load(spec, dataclasses.replace(config, **changes),
                                          native_size=False if request.scale > 0 else None)
        except (ValueError, OSError) as err:  # OSError: e.g. a path name too long
            self.get_logger().error(f"load_object failed: {err}")
            return refuse(str(err))
        self.attempts, self.exploration_done = 0, False
        self._waiting_since = None
        self._publish_object()
        response.success = True
        response.message = f"loaded {placement.object_id}"
        response.object = self._object_info()
        return response


def main(argv: list[str] | None = None) -> int:
    return spin_node(SimNode, "sim_node", num_threads=2, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
