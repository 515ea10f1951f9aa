"""tactile_bridge: a real driver's Image + PoseStamped streams in, TactileContact touches out.

Subscribes ``tactile/raw`` (sensor_msgs/Image) and ``tactile/pose`` (geometry_msgs/PoseStamped,
the pose of the sensor frame, or of a frame ``sensor_offset_*`` away from it) with sensor-data
QoS, matches each image to the pose nearest in stamp, converts and resizes it to the model's
penetration map, decides contact robustly, and publishes one TactileContact per touch on
``tactile`` per the contract. The core is touchsdf_perception.tactile_bridge; every dropped
frame is counted by cause on /diagnostics.
"""

from __future__ import annotations

import sys
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import Image
from touchsdf_common.tactip import TacTipGeometry
from touchsdf_msgs_py import array_to_image, image_to_array, matrix_to_pose, pose_to_matrix
from touchsdf_msgs_py import topics as contract
from touchsdf_msgs_py.node_health import NodeHealth
from touchsdf_msgs_py.node_main import spin_node
from touchsdf_msgs_py.params import descriptor

from touchsdf_msgs.msg import ObjectInfo, TactileContact
from touchsdf_perception.tactile_bridge import (
    EMIT_MODES,
    ENCODINGS,
    BridgeConfig,
    ContactEpisodes,
    Frame,
    PoseBuffer,
    contact_area_px,
    fit_to_model,
    image_to_penetration,
    load_preprocess,
    run_preprocess,
    stamp_seconds,
)

PENDING_IMAGES = 8  # images waiting for a pose that has not arrived yet
TIMER_PERIOD_S = 0.05  # pending images and open episodes are checked this often
WAITING_TOUCHES = 100  # touches held until the first ObjectInfo names the object


def _float(text: str, lo: float, hi: float) -> ParameterDescriptor:
    return descriptor(text, lo, hi, read_only=True)


def _int(text: str, lo: int, hi: int) -> ParameterDescriptor:
    return descriptor(text, lo, hi, integer=True, read_only=True)


def offset_matrix(xyz_m, rpy_rad) -> np.ndarray:
    """4x4 pose-frame <- sensor-frame transform from a translation and roll/pitch/yaw."""
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", list(rpy_rad)).as_matrix()
    out[:3, 3] = list(xyz_m)
    return out


class TactileBridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("tactile_bridge")
        p = self.declare_parameter
        p("sensor_config", "", ParameterDescriptor(
            description="sensor geometry YAML ('tactip:' section); empty: touchsdf_common's "
            "config/tactip.yaml. Gives the model image size, skin radius and contact threshold",
            read_only=True))
        p("crop_px", [0], ParameterDescriptor(
            description="x, y, width, height of the sensor's square in the raw image; [0]: the "
            "centred square", read_only=True))
        p("depth_scale_16uc1_m", 0.001, _float("metres per 16UC1/mono16 count (mm: 0.001)",
                                               1e-9, 1.0))
        p("intensity_to_depth_m", 0.005 / 255.0, _float(
            "metres of penetration per 8-bit intensity step (mono8/rgb8/bgr8)", 1e-9, 1.0))
        p("intensity_offset", 0.0, _float("intensity of the undeformed skin (subtracted)",
                                          -65535.0, 65535.0))
        p("pose_tolerance_s", 0.02, _float("largest |image stamp - pose stamp|, seconds",
                                           1e-6, 10.0))
        p("pose_wait_s", 0.2, _float("how long an image waits for a pose not yet received, "
                                     "seconds", 0.0, 10.0))
        p("contact_min_area_px", 200, _int("contact pixels (model resolution) that make a "
                                           "contact", 1, 1 << 20))
        p("noise_std_m", -1.0, _float("per-pixel noise std of the sensor, metres; negative: "
                                      "estimate it from each image", -1.0, 0.005))
        p("emit", "peak", ParameterDescriptor(
            description=f"one of {', '.join(EMIT_MODES)}: peak publishes the frame of largest "
            "contact of each contact episode when it ends; every publishes each in-contact frame",
            read_only=True))
        p("episode_timeout_s", 0.5, _float("peak: a contact episode ends after this long "
                                           "without frames, seconds", 0.01, 60.0))
        p("episode_max_travel_m", 0.01, _float(
            "peak: a contact frame whose sensor origin is this far from the episode's first "
            "frame starts a new touch (a release frame lost on the best-effort link), metres",
            1e-4, 10.0))
        p("preprocess", "", ParameterDescriptor(
            description="module:function applied to every converted map (float32 metres, "
            "N x N -> N x N) before contact detection; empty: identity. The place for a "
            "real-to-sim image translation model", read_only=True))
        p("sensor_offset_xyz_m", [0.0, 0.0, 0.0], ParameterDescriptor(
            description="sensor frame origin in the frame of tactile/pose, metres",
            read_only=True))
        p("sensor_offset_rpy_rad", [0.0, 0.0, 0.0], ParameterDescriptor(
            description="sensor frame orientation in the frame of tactile/pose (roll, pitch, "
            "yaw about fixed x, y, z), radians", read_only=True))
        p("frame_id", "world", ParameterDescriptor(
            description="the only tactile/pose frame accepted (the contract's world frame)",
            read_only=True))
        p("object_id", "", ParameterDescriptor(
            description="object id stamped on the touches; empty: the latest ObjectInfo's (touches "
            "made before the first one arrives wait for it: recon takes only its object's)",
            read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.geometry = TacTipGeometry.from_yaml(g("sensor_config") or None)
        crop = [int(v) for v in g("crop_px")]
        self.config = BridgeConfig(
            image_size_px=int(self.geometry.image_size_px),
            crop_px=() if crop == [0] else tuple(crop),
            depth_scale_16uc1_m=g("depth_scale_16uc1_m"),
            intensity_to_depth_m=g("intensity_to_depth_m"),
            intensity_offset=g("intensity_offset"), pose_tolerance_s=g("pose_tolerance_s"),
            contact_min_area_px=g("contact_min_area_px"), noise_std_m=g("noise_std_m"),
            emit=g("emit"), episode_timeout_s=g("episode_timeout_s"),
            episode_max_travel_m=g("episode_max_travel_m"),
            max_penetration_m=float(self.geometry.skin_radius_m))
        self.pose_wait_s = g("pose_wait_s")
        self.frame_id = g("frame_id")
        self.fixed_object_id = g("object_id")
        self.object_id: str | None = self.fixed_object_id or None  # None: no ObjectInfo yet
        self.waiting_for_object: deque = deque()  # touches made before that
        try:
            self.offset = offset_matrix(g("sensor_offset_xyz_m"), g("sensor_offset_rpy_rad"))
        except ValueError as err:
            raise ValueError(f"bad sensor_offset_*: {err}") from None
        self.preprocess = load_preprocess(g("preprocess"))
        self.poses = PoseBuffer(self.config.pose_history_s)
        self.episodes = ContactEpisodes(self.config.emit, self.config.episode_timeout_s,
                                        self.config.episode_max_travel_m)
        self.pending: deque[tuple[Image, float]] = deque()  # (image, arrival monotonic s)
        self._last_frame_wall = time.monotonic()
        self.last_image_stamp_s: float | None = None
        self.touch_ids: dict[str, int] = {}
        self.health = NodeHealth(self, "touchsdf_perception")
        self.publisher = self.create_publisher(TactileContact, contract.TACTILE,
                                               contract.TACTILE_QOS)
        self.create_subscription(Image, contract.TACTILE_RAW, self._on_image,
                                 contract.BRIDGE_INPUT_QOS)
        self.create_subscription(PoseStamped, contract.TACTILE_POSE, self._on_pose,
                                 contract.BRIDGE_INPUT_QOS)
        self.create_subscription(ObjectInfo, contract.OBJECT, self._on_object,
                                 contract.OBJECT_QOS)
        self._last_tick = time.monotonic()
        self.create_timer(TIMER_PERIOD_S, self._on_timer)
        self.create_timer(1.0, self.health.publish_diagnostics)
        self.get_logger().info(
            f"{contract.TACTILE_RAW} + {contract.TACTILE_POSE} -> {contract.TACTILE}: "
            f"{self.config.image_size_px} px maps, emit {self.config.emit}, pose tolerance "
            f"{self.config.pose_tolerance_s * 1e3:.0f} ms"
            + (f", preprocess {g('preprocess')}" if g("preprocess") else ""))

    # ------------------------------------------------------------------------------ input
    def _on_object(self, msg: ObjectInfo) -> None:
        if self.fixed_object_id:
            return
        self.object_id = msg.object_id
        while self.waiting_for_object:  # recon takes only touches of its object: name them
            self._publish(self.waiting_for_object.popleft())

    def _on_pose(self, msg: PoseStamped) -> None:
        self.health.count("poses_received")
        if not self.health.frame_ok(msg.header, self.frame_id, "unknown_pose_frame",
                                    what="pose frame"):
            return
        try:
            pose = pose_to_matrix(msg.pose) @ self.offset
            self.poses.add(stamp_seconds(msg.header.stamp), pose, msg.header.frame_id)
        except ValueError as err:
            cause = "out_of_order_pose" if "older than" in str(err) else "bad_pose"
            self.health.reject(cause, str(err))
            return
        self._drain_pending()

    def _on_image(self, msg: Image) -> None:
        self.health.count("received")
        stamp_s = stamp_seconds(msg.header.stamp)
        if self.last_image_stamp_s is not None and stamp_s <= self.last_image_stamp_s:
            self.health.reject("out_of_order_image", f"image stamp {stamp_s:.3f} s is not after "
                               f"the last one ({self.last_image_stamp_s:.3f} s)")
            return
        self.last_image_stamp_s = stamp_s
        match = self.poses.lookup(stamp_s, self.config.pose_tolerance_s)
        if match is None:
            newest = self.poses.newest_stamp()
            if newest is None or newest < stamp_s + self.config.pose_tolerance_s:
                if len(self.pending) >= PENDING_IMAGES:
                    self._drop_no_pose(self.pending.popleft()[0])
                self.pending.append((msg, time.monotonic()))  # its pose may still come
                return
            self._drop_no_pose(msg)
            return
        self._process(msg, match)

    def _drain_pending(self, now_s: float | None = None) -> None:
        """Process waiting images whose pose arrived; drop the ones that waited too long."""
        while self.pending:
            msg, arrival = self.pending[0]
            stamp_s = stamp_seconds(msg.header.stamp)
            match = self.poses.lookup(stamp_s, self.config.pose_tolerance_s)
            if match is not None:
                self.pending.popleft()
                self._process(msg, match)
                continue
            newest = self.poses.newest_stamp()
            passed = newest is not None and newest >= stamp_s + self.config.pose_tolerance_s
            waited = now_s is not None and now_s - arrival > self.pose_wait_s
            if passed or waited:
                self.pending.popleft()
                self._drop_no_pose(msg)
                continue
            break

    def _drop_no_pose(self, msg: Image) -> None:
        self.health.reject("no_pose_within_tolerance", f"no pose within "
                           f"{self.config.pose_tolerance_s * 1e3:.0f} ms of image stamp "
                           f"{stamp_seconds(msg.header.stamp):.3f} s")

    def _process(self, msg: Image, match: tuple[np.ndarray, str]) -> None:
        """Convert, check and classify one image whose pose ``match`` (pose, frame) was found."""
        started = time.perf_counter()
        self._last_frame_wall = time.monotonic()
        stamp_s = stamp_seconds(msg.header.stamp)
        if msg.encoding not in ENCODINGS:
            self.health.reject("bad_encoding", f"encoding {msg.encoding!r}; known: "
                               f"{', '.join(ENCODINGS)}")
            return
        try:
            data = image_to_array(msg, require_finite=False)
            penetration = fit_to_model(image_to_penetration(data, msg.encoding, self.config),
                                       self.config)
        except ValueError as err:
            self.health.reject("bad_image", str(err))
            return
        try:
            penetration = run_preprocess(self.preprocess, penetration)
        except Exception as err:  # noqa: BLE001 - a user's hook must not end the node
            self.health.reject("preprocess_error", repr(err))
            return
        pose, frame_id = match
        area = contact_area_px(penetration, self.config)
        in_contact = area >= self.config.contact_min_area_px
        self.health.gauge("bridge_time_s", time.perf_counter() - started)
        frame = Frame(stamp_s, msg.header.stamp, penetration, pose, frame_id, area)
        if not in_contact:
            self.health.count("frames_without_contact")
        touch = self.episodes.push(frame, in_contact)
        if touch is not None:
            self._publish(touch)

    def _on_timer(self) -> None:
        now = time.monotonic()
        late = now - self._last_tick > 2 * TIMER_PERIOD_S
        self._last_tick = now
        if late:
            # The process was starved (a busy CPU): the pose an image waits for, or the next frame
            # of an open episode, may be queued behind this tick. The wall-clock rules below wait
            # for a tick on time, after the executor has run the callbacks that are ready now.
            self.health.count("late_timer_ticks")
            self._drain_pending()
            return
        self._drain_pending(now)
        # a stream that stops ends the open contact episode (wall clock: stamps may be a bag's)
        if now - self._last_frame_wall > self.config.episode_timeout_s:
            touch = self.episodes.take()
            if touch is not None:
                self._publish(touch)

    # ------------------------------------------------------------------------------ output
    def _publish(self, frame) -> None:
        if self.object_id is None:  # the operator's ObjectInfo has not come yet: hold it
            if len(self.waiting_for_object) >= WAITING_TOUCHES:
                self.waiting_for_object.popleft()
                self.health.problem("no_object_info", f"{WAITING_TOUCHES} touches wait for an "
                                    "ObjectInfo on `object` (or set object_id): oldest dropped")
            self.waiting_for_object.append(frame)
            return
        touch_id = self.touch_ids.get(self.object_id, 0)
        self.touch_ids[self.object_id] = touch_id + 1
        intensity = float(self.geometry.mean_intensity(frame.penetration))
        msg = TactileContact(touch_id=touch_id, object_id=self.object_id,
                             mean_intensity=intensity, in_contact=True)
        msg.header.frame_id = frame.frame_id
        msg.header.stamp = frame.stamp
        msg.image = array_to_image(frame.penetration)
        msg.image.header = msg.header
        msg.sensor_pose = matrix_to_pose(frame.pose)
        self.publisher.publish(msg)
        self.health.count("published")
        self.get_logger().info(f"touch {touch_id} of '{self.object_id}': contact "
                               f"{frame.contact_area_px} px at {frame.stamp_s:.3f} s")


def main(argv: list[str] | None = None) -> int:
    # the node's callbacks share its default mutually exclusive group: they never overlap
    return spin_node(TactileBridgeNode, "tactile_bridge", num_threads=2, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
