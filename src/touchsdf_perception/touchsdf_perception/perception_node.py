"""perception_node: TactileContact in, LocalSurface (world-frame points + normals) out.

The subscription callback only validates and queues; a worker thread (touchsdf_common.worker, the
scaffold recon_node's fit worker uses too) runs the predictor, taking everything queued (up to
max_batch) in one batch when a backlog forms. Bad contacts are counted per
cause, logged once per cause and dropped; the node keeps serving.
"""

from __future__ import annotations

import sys
import time
from collections import deque

import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from touchsdf_common.worker import QueueWorker
from touchsdf_msgs_py import array_to_pointcloud2, image_to_array, pose_to_matrix
from touchsdf_msgs_py import topics as contract
from touchsdf_msgs_py.node_health import NodeHealth
from touchsdf_msgs_py.node_main import spin_node
from touchsdf_msgs_py.params import descriptor

from touchsdf_msgs.msg import LocalSurface, TactileContact

SEEN_TOUCHES = 10000  # (object, touch id) pairs remembered to drop duplicates (bounded memory)


def _int(text: str, lo: int, hi: int, read_only: bool = True) -> ParameterDescriptor:
    return descriptor(text, lo, hi, integer=True, read_only=read_only)


class PerceptionNode(Node):
    def __init__(self) -> None:
        super().__init__("perception_node")
        from touchsdf_common.tactip import TacTipGeometry

        from touchsdf_perception.contact_segmentation import SegmentationConfig
        from touchsdf_perception.patches import PatchConfig
        from touchsdf_perception.predictor import MODES, PatchPredictor
        from touchsdf_perception.touch_cnn import shipped_model_dir

        p = self.declare_parameter
        p("mode", "cnn", ParameterDescriptor(
            description=f"how images become patches: {', '.join(MODES)}", read_only=True))
        p("checkpoint", "", ParameterDescriptor(
            description="model directory (touch_cnn.pt + card.json); empty: the shipped one",
            read_only=True))
        p("points_per_patch", 500, _int("surface points per patch", 1, 100000))
        p("offset_points_per_patch", 0, _int("extra samples along normals per patch", 0, 100000))
        p("sigma", 0.0005, ParameterDescriptor(
            description="std of the along-normal offsets, metres", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.01, step=0.0)]))
        p("max_batch", 16, _int("contacts per inference batch when a backlog forms (<= max_queue)",
                                1, 256, read_only=False))
        p("max_queue", 500, _int("contacts waiting for inference before new ones are rejected "
                                 "(>= max_batch)", 1, 100000, read_only=False))
        p("tactile_durability", "transient_local", ParameterDescriptor(
            description="durability of the tactile subscription: transient_local (the contract; "
            "a restarted node receives the touches it missed) or volatile (to match a volatile "
            "driver)", read_only=True))
        p("num_threads", 1, _int("torch intra-op threads", 1, 64))
        p("frame_id", "world", ParameterDescriptor(
            description="the only sensor_pose frame accepted (and the output frame)",
            read_only=True))
        p("sensor_config", "", ParameterDescriptor(
            description="sensor geometry YAML (a 'tactip:' section as in touchsdf_common's "
            "config/tactip.yaml); empty: that shared file; in cnn mode it must match the model",
            read_only=True))
        p("segment_contact", True, ParameterDescriptor(
            description="cut each penetration map to its contact region before prediction "
            "(needed for noisy real images; a no-op on clean simulated ones)", read_only=True))
        p("noise_std_m", -1.0, ParameterDescriptor(
            description="per-pixel noise std of the sensor, metres; negative: estimate it from "
            "each image", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=-1.0, to_value=0.005, step=0.0)]))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        self.frame_id = g("frame_id")
        self.max_batch, self.max_queue = g("max_batch"), g("max_queue")
        if self.max_batch > self.max_queue:
            raise ValueError(f"max_batch ({self.max_batch}) must not exceed max_queue "
                             f"({self.max_queue})")
        config = PatchConfig(num_surface_points=g("points_per_patch"),
                             num_offset_points=g("offset_points_per_patch"),
                             offset_sigma_m=g("sigma"))
        mode = g("mode")
        model_dir = (g("checkpoint") or str(shipped_model_dir())) if mode == "cnn" else None
        geometry = TacTipGeometry.from_yaml(g("sensor_config") or None)
        segmentation = SegmentationConfig(enabled=g("segment_contact"),
                                          noise_std_m=g("noise_std_m"))
        self.predictor = PatchPredictor(mode, model_dir, geometry=geometry, config=config,
                                        num_threads=g("num_threads"),
                                        segmentation=segmentation)
        self.method = mode
        self.image_size = self.predictor.image_size_px
        self.health = NodeHealth(self, "touchsdf_perception")
        self.publisher = self.create_publisher(LocalSurface, contract.LOCAL_SURFACE,
                                               contract.LOCAL_SURFACE_QOS)
        self.create_subscription(
            TactileContact, contract.TACTILE, self._on_contact,
            contract.with_durability(contract.TACTILE_QOS, g("tactile_durability")),
            event_callbacks=self.health.subscription_events(
                contract.TACTILE, "tactile_durability:=volatile"))
        self.create_timer(1.0, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._queue: deque[tuple[TactileContact, np.ndarray, np.ndarray, float]] = deque()
        self._seen: set[tuple[str, int]] = set()
        self._seen_order: deque[tuple[str, int]] = deque()
        self.worker = QueueWorker("inference", ready=lambda: bool(self._queue),
                                  take=self._take_batch, process=self._process,
                                  on_error=lambda err: self.health.reject("inference_error",
                                                                          repr(err)))
        self.worker.start()
        self.get_logger().info(
            f"mode {mode}" + (f" ({model_dir})" if model_dir else "") + f", {config.num_surface_points}"
            f" points per patch, batches up to {self.max_batch}")

    # ------------------------------------------------------------------------------ input
    def _on_contact(self, msg: TactileContact) -> None:
        self.health.count("received")
        key = (msg.object_id, int(msg.touch_id))
        if key in self._seen:
            self.health.reject("duplicate_touch_id", f"touch {msg.touch_id} of '{msg.object_id}'"
                               " arrived twice")
            return
        if not self.health.frame_ok(msg.header, self.frame_id, what="sensor_pose frame"):
            return
        try:
            image = image_to_array(msg.image)
            if msg.image.encoding != "32FC1":
                raise ValueError(f"encoding {msg.image.encoding}, expected 32FC1 (metres)")
            if image.shape != (self.image_size, self.image_size):
                raise ValueError(f"image is {image.shape[0]}x{image.shape[1]}, expected "
                                 f"{self.image_size}x{self.image_size}")
            if image.min() < 0:
                raise ValueError("penetration map has negative values")
            if image.max() > self.predictor.grid.skin_radius_m:  # deeper than the skin is thick
                raise ValueError(f"penetration {image.max():.3g} m exceeds the skin radius "
                                 f"{self.predictor.grid.skin_radius_m} m")
        except ValueError as err:
            self.health.reject("bad_image", str(err))
            return
        try:
            pose = pose_to_matrix(msg.sensor_pose)
            if np.abs(pose[:3, 3]).max() > 1e3:  # patches are float32 metres: stay lab-sized
                raise ValueError(f"sensor position {pose[:3, 3].tolist()} is over 1 km away")
        except ValueError as err:
            self.health.reject("bad_pose", str(err))
            return
        if not msg.in_contact or image.max() <= 0:
            self.health.reject("no_contact", f"touch {msg.touch_id} has no contact")
            return
        with self.worker.condition:
            if len(self._queue) >= self.max_queue:
                self.health.reject("queue_full", f"{self.max_queue} contacts already waiting")
                return
            self._remember(key)
            self._queue.append((msg, image, pose, time.monotonic()))
            self.worker.notify()

    def accepted(self, object_id: str, touch_id: int) -> bool:
        """Whether this touch was accepted (queued) among the last SEEN_TOUCHES."""
        with self.worker.condition:
            return (object_id, int(touch_id)) in self._seen

    def queue_depth(self) -> int:
        with self.worker.condition:
            return len(self._queue)

    def _remember(self, key: tuple[str, int]) -> None:
        """Mark a touch as seen, forgetting the oldest beyond SEEN_TOUCHES (holds the worker's
        condition)."""
        self._seen.add(key)
        self._seen_order.append(key)
        while len(self._seen_order) > SEEN_TOUCHES:
            self._seen.discard(self._seen_order.popleft())

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Cross-checks the descriptors cannot express; a refused change says why."""
        new = {p.name: p.value for p in params}
        batch = new.get("max_batch", self.max_batch)
        queue = new.get("max_queue", self.max_queue)
        if batch > queue:
            return SetParametersResult(successful=False, reason=(
                f"max_batch ({batch}) must not exceed max_queue ({queue})"))
        with self.worker.condition:
            self.max_batch, self.max_queue = batch, queue
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------------------ worker
    def _take_batch(self) -> list:  # holds the worker's condition
        return [self._queue.popleft() for _ in range(min(self.max_batch, len(self._queue)))]

    def _process(self, batch: list) -> None:
        started = time.perf_counter()
        patches = self.predictor.predict(np.stack([b[1] for b in batch]),
                                         np.stack([b[2] for b in batch]))
        per_contact = (time.perf_counter() - started) / len(batch)
        self.health.gauge("inference_time_per_contact_s", per_contact)
        self.health.gauge("last_batch_size", len(batch))
        for (msg, _image, _pose, queued), patch in zip(batch, patches, strict=True):
            if len(patch) == 0:
                self.health.reject("empty_patch", f"touch {msg.touch_id} gave no points")
                continue
            try:
                self._publish(msg, patch, per_contact)
            except Exception as err:  # noqa: BLE001 - one bad patch must not end the worker
                self.health.reject("publish_error", f"touch {msg.touch_id}: {err!r}")
                continue
            self.health.gauge("latency_s", time.monotonic() - queued)

    def _publish(self, contact: TactileContact, patch, inference_time: float) -> None:
        out = LocalSurface(touch_id=contact.touch_id, object_id=contact.object_id,
                           sensor_pose=contact.sensor_pose, method=self.method,
                           inference_time=float(inference_time))
        out.header = contact.header
        cloud = np.concatenate([patch.points_world, patch.normals_world,
                                patch.sdf_offsets[:, None]], axis=1)
        out.points = array_to_pointcloud2(cloud, header=contact.header)
        self.publisher.publish(out)
        self.health.count("published")

    def _publish_diagnostics(self) -> None:
        self.health.gauge("queue_depth", self.queue_depth())
        self.health.publish_diagnostics()

    def stop(self) -> None:
        self.worker.stop(timeout_s=5.0)


def main(argv: list[str] | None = None) -> int:
    return spin_node(PerceptionNode, "perception_node", num_threads=2, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
