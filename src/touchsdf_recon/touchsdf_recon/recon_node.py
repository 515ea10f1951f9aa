"""recon_node: LocalSurface patches in, DeepSDF reconstructions out.

A thin adapter around the session core (recon_session.py): the subscription callbacks only
validate, convert and queue; the core's fit worker takes every patch that arrived since the last
fit (coalescing bursts into one fit), warm-starts the latent, meshes at the live resolution, and
this node publishes `reconstruction` (+ `mesh_marker`, `placement`). Services: `reset` (std_srvs/Trigger)
and `reconstruct` (final mesh at a requested resolution, optionally written to a file). With
`suggest_touches` on, the worker also ranks the next touches after every fit (active_touch.py:
where the shape is least certain) and `suggest_touch` (touchsdf_msgs/SuggestTouch) answers
with them at once.

Every accepted patch is also written to a session store on disk (session_store.py), so a node
killed mid-session and restarted recovers every touch once the sim's latched ObjectInfo arrives
again; `reset` clears memory and store deliberately and says so.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import sys
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, Vector3
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger
from touchsdf_msgs_py import arrays_to_mesh, matrix_to_pose, pointcloud2_to_array, pose_to_matrix
from touchsdf_msgs_py import topics as contract
from touchsdf_msgs_py.node_health import NodeHealth
from touchsdf_msgs_py.node_main import spin_node
from visualization_msgs.msg import Marker

from touchsdf_msgs.msg import LocalSurface, ObjectInfo, PlacementEstimate, Reconstruction
from touchsdf_msgs.srv import Reconstruct, SuggestTouch
from touchsdf_recon.active_touch import OBJECTIVE_UNITS
from touchsdf_recon.ground_truth import GroundTruthRefusedError, allowed_roots, load_ground_truth
from touchsdf_recon.precision import precision_label
from touchsdf_recon.recon_session import IncomingPatch, ObjectAnnouncement, ReconSession, Update

POINT_FIELDS = ("x", "y", "z", "normal_x", "normal_y", "normal_z")
MAX_POINTS_PER_PATCH = 200_000  # a TacTip patch has ~10^3 points; far more is a broken sender


def default_session_dir(node_name: str) -> Path:
    """<cache>/recon_sessions/domain<id>_<node>: one store per recon node of one graph."""
    from touchsdf_common.cache import cache_root

    root = cache_root()
    domain = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
    return root / "recon_sessions" / f"domain{domain}_{re.sub(r'[^A-Za-z0-9_]+', '_', node_name)}"


class ReconNode(Node):
    def __init__(self) -> None:
        super().__init__("recon_node")
        from touchsdf_recon.reconstructor import ReconConfig, Reconstructor

        self.declare_parameter("config", "", ParameterDescriptor(
            description="reconstruction YAML (empty: the shipped config/recon.yaml)",
            read_only=True))
        self.declare_parameter("model_dir", "", ParameterDescriptor(
            description="DeepSDF model folder (empty: the config's, i.e. the shipped model)",
            read_only=True))
        self.declare_parameter("ground_truth_roots", [""], ParameterDescriptor(
            description="folders besides the touchsdf cache whose meshes ObjectInfo.mesh_uri may "
            "name as ground truth ([\"\"]: the cache only); other URIs are refused and counted",
            read_only=True))
        self.declare_parameter("frame_id", "world", ParameterDescriptor(
            description="the only frame accepted for patches (and the output frame)",
            read_only=True))
        self.declare_parameter("publish_marker", True, ParameterDescriptor(
            description="also publish mesh_marker (TRIANGLE_LIST) for RViz/Foxglove"))
        self.declare_parameter("live_resolution", 0, ParameterDescriptor(
            description="cells per axis of the meshes published after each fit (0: the config's "
            "live_meshing.resolution); resolution / coarse_resolution must be a power of two",
            integer_range=[IntegerRange(from_value=0, to_value=512, step=1)]))
        self.declare_parameter("session_store", True, ParameterDescriptor(
            description="keep every accepted patch on disk so a restarted node recovers the "
            "session", read_only=True))
        self.declare_parameter("session_dir", "", ParameterDescriptor(
            description="session store folder (empty: $TOUCHSDF_CACHE or ~/.cache/"
            "touchsdf, then recon_sessions/domain<ROS_DOMAIN_ID>_<node>)", read_only=True))
        self.declare_parameter("local_surface_durability", "transient_local", ParameterDescriptor(
            description="durability of the local_surface subscription: transient_local (the "
            "contract; recovers patches published while this node was down) or volatile (to "
            "match a volatile publisher)", read_only=True))
        self.declare_parameter("placement", "", ParameterDescriptor(
            description="known: ObjectInfo's pose and scale are the truth; estimate: they are a "
            "prior and the fit estimates position, yaw and size with the shape; '' = the "
            "config's placement.mode (known)", read_only=True))
        self.declare_parameter("suggest_touches", True, ParameterDescriptor(
            description="rank the next touches after every fit (about 0.2 s on 2 cores) and "
            "answer suggest_touch with them (active touch)"))
        self.declare_parameter("suggestions", 64, ParameterDescriptor(
            description="candidate touches kept per fit, best first, at least "
            "active_touch.suggestion_spacing_m apart",
            integer_range=[IntegerRange(from_value=1, to_value=256, step=1)]))
        path = self.get_parameter("config").value or None
        config = ReconConfig.from_yaml(path)
        placement = self.get_parameter("placement").value
        if placement:
            if placement not in ("known", "estimate"):
                raise ValueError(f"parameter placement must be 'known', 'estimate' or '', got "
                                 f"{placement!r}")
            config = dataclasses.replace(config, placement=dataclasses.replace(
                config.placement, mode=placement))
        if self.get_parameter("model_dir").value:
            config = dataclasses.replace(config, model_dir=self.get_parameter("model_dir").value)
        live = self.get_parameter("live_resolution").value
        if live:
            config = dataclasses.replace(config, live_meshing=self._live_meshing(config, live))
        surface_qos = contract.with_durability(contract.LOCAL_SURFACE_QOS,
                                               self.get_parameter("local_surface_durability").value)
        recon = Reconstructor(config)
        self.frame_id = self.get_parameter("frame_id").value
        self.ground_truth_roots = allowed_roots(self.get_parameter("ground_truth_roots").value)
        self.health = NodeHealth(self, "touchsdf_recon")
        store = None
        if self.get_parameter("session_store").value:
            from touchsdf_recon.session_store import SessionStore

            store = SessionStore(self.get_parameter("session_dir").value
                                 or default_session_dir(self.get_fully_qualified_name()))
        self.session = ReconSession(recon, self.health, store, on_update=self._publish_update,
                                    suggestions=self._suggestion_count)
        self.last_published: Reconstruction | None = None  # the last fit's message (diagnostics)

        self.reconstruction_pub = self.create_publisher(Reconstruction, contract.RECONSTRUCTION,
                                                        contract.RECONSTRUCTION_QOS)
        self.marker_pub = self.create_publisher(Marker, contract.MESH_MARKER,
                                                contract.MESH_MARKER_QOS)
        self.placement_pub = self.create_publisher(PlacementEstimate, contract.PLACEMENT,
                                                   contract.PLACEMENT_QOS)
        inputs = MutuallyExclusiveCallbackGroup()
        self.create_subscription(
            LocalSurface, contract.LOCAL_SURFACE, self._on_patch, surface_qos,
            callback_group=inputs, event_callbacks=self.health.subscription_events(
                contract.LOCAL_SURFACE, "local_surface_durability:=volatile"))
        self.create_subscription(ObjectInfo, contract.OBJECT, self._on_object,
                                 contract.OBJECT_QOS, callback_group=inputs)
        services = ReentrantCallbackGroup()
        self.create_service(Trigger, "reset", self._on_reset, callback_group=services)
        self.create_service(Reconstruct, "reconstruct", self._on_reconstruct,
                            callback_group=services)
        self.create_service(SuggestTouch, contract.SUGGEST_TOUCH, self._on_suggest_touch,
                            callback_group=services)
        self.create_timer(1.0, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.session.worker.start()
        self.get_logger().info(
            f"model {config.resolved_model_dir()} (latent {self.recon.mean_latent.numel()}), "
            f"live meshes at {config.live_meshing.resolution}^3, placement "
            f"{config.placement.mode}, decoder in "
            f"{precision_label(self.recon.fit_config.bf16)}, session store "
            + (str(store.directory) if store else "off"))

    @property
    def recon(self):
        """The session's Reconstructor (hold session.lock to use it beside the worker)."""
        return self.session.recon

    # ------------------------------------------------------------------------------ parameters
    @staticmethod
    def _live_meshing(config, resolution: int):
        """config.live_meshing at another resolution (ValueError with the reason if invalid)."""
        return dataclasses.replace(config.live_meshing, resolution=int(resolution))

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Checks beyond the descriptors' types and ranges; a refused change says why."""
        for param in params:
            if param.name == "live_resolution" and param.value:
                try:
                    meshing = self._live_meshing(self.recon.config, param.value)
                except ValueError as err:
                    return SetParametersResult(successful=False, reason=f"live_resolution: {err}")
                with self.session.lock:
                    self.recon.config = dataclasses.replace(self.recon.config,
                                                            live_meshing=meshing)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------------------ inputs
    def _on_object(self, msg: ObjectInfo) -> None:
        try:
            pose = pose_to_matrix(msg.pose)
            if not (msg.scale > 0 and math.isfinite(msg.scale)):
                raise ValueError(f"scale must be > 0, got {msg.scale}")
            if msg.header.frame_id != self.frame_id:
                raise ValueError(f"frame '{msg.header.frame_id}', expected '{self.frame_id}'")
            try:
                truth = load_ground_truth(msg.mesh_uri, self.ground_truth_roots)
            except GroundTruthRefusedError as err:  # the placement is still good: keep the object
                self.health.problem("ground_truth_refused", str(err))
                truth = None
            if truth is not None and (len(truth[1]) == 0 or not np.isfinite(truth[0]).all()):
                raise ValueError(f"ground-truth mesh {msg.mesh_uri} has no triangles or "
                                 "non-finite vertices")
        except ValueError as err:
            self.health.reject("bad_object", str(err))
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        change = self.session.announce(
            ObjectAnnouncement(msg.object_id, pose, msg.scale, stamp_ns, msg.mesh_uri), truth)
        if change.kind == "new_ground_truth":
            self.get_logger().info(f"ground truth of {msg.object_id} now {msg.mesh_uri!r}")
        if change.kind != "new":
            return
        self.get_logger().info(f"object {msg.object_id} (scale {msg.scale:.3f}); "
                               + ("ground truth known" if truth else "no ground truth")
                               + (f"; recovered {change.recovered} touches from the session "
                                  "store" if change.recovered else ""))

    def _on_patch(self, msg: LocalSurface) -> None:
        self.health.count("received")
        if not self.health.frame_ok(msg.header, self.frame_id):
            return
        count = msg.points.width * msg.points.height
        if count > MAX_POINTS_PER_PATCH:
            self.health.reject("too_many_points", f"touch {msg.touch_id} has {count} points "
                               f"(at most {MAX_POINTS_PER_PATCH})")
            return
        try:
            cloud = pointcloud2_to_array(msg.points, POINT_FIELDS)
            sdf = None
            if "sdf" in {f.name for f in msg.points.fields}:  # optional
                sdf = pointcloud2_to_array(msg.points, ("sdf",))[:, 0]
        except ValueError as err:
            self.health.reject("bad_points", str(err))
            return
        sensor_pose = None  # where the sensor stood: free space (recon.yaml sensor_free_space)
        if self.session.recon.config.sensor_free_space.enabled:
            try:
                sensor_pose = pose_to_matrix(msg.sensor_pose)
            except ValueError as err:  # the surface points are still good: keep them
                self.health.problem("sensor_pose_unusable", f"touch {msg.touch_id}: {err}; "
                                    "its patch is kept without the sensor's free space")
        self.session.queue_patch(IncomingPatch(msg.object_id, int(msg.touch_id), cloud[:, :3],
                                               cloud[:, 3:], sdf, sensor_pose))

    # ------------------------------------------------------------------------------ outputs
    def _suggestion_count(self) -> int:
        if not self.get_parameter("suggest_touches").value:
            return 0
        return int(self.get_parameter("suggestions").value)

    def _publish_update(self, update: Update) -> None:
        """Publish one fit of the session (its worker calls this, holding the session lock)."""
        fit, mesh = update.fit, update.mesh
        msg = self._message(fit, mesh)
        self.reconstruction_pub.publish(msg)
        self.placement_pub.publish(self._placement_message(fit, msg.header))
        if self.get_parameter("publish_marker").value:
            self.marker_pub.publish(self._marker(msg))
        self.get_logger().info(
            f"{fit.num_touches} touches: loss {fit.result.loss:.4f} in {fit.result.iterations} "
            f"iterations, {fit.result.time_s:.2f} s fit + {mesh.time_s:.2f} s mesh"
            + (f", CD {msg.chamfer_distance:.5f}" if math.isfinite(msg.chamfer_distance) else ""))
        self.last_published = msg

    def _message(self, fit, mesh, resolution: int | None = None) -> Reconstruction:
        from touchsdf_recon.metrics import mesh_metrics

        msg = Reconstruction(object_id=self.session.object.object_id, num_touches=fit.num_touches,
                             touch_ids=[int(t) for t in fit.touch_ids],
                             latent=fit.result.latent.numpy().astype(np.float32).tolist(),
                             loss=float(fit.result.loss), iterations=fit.result.iterations,
                             optimisation_time=float(fit.result.time_s),
                             meshing_time=float(mesh.time_s),
                             mesh_resolution=int(resolution
                                                 or self.recon.config.live_meshing.resolution),
                             chamfer_distance=math.nan, fscore_1pct=math.nan)
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        if not mesh.empty:
            msg.mesh = arrays_to_mesh(self.recon.to_world(mesh.vertices), mesh.faces)
            # the ground truth is in the true object frame; an estimated placement's mesh is not
            truth = self.session.ground_truth
            if truth is not None and not self.recon.estimating:
                metrics = mesh_metrics(mesh.vertices, mesh.faces, *truth)
                msg.chamfer_distance = float(metrics["chamfer_distance"])
                msg.fscore_1pct = float(metrics["fscore_1pct"])
        return msg

    def _placement_message(self, fit, header) -> PlacementEstimate:
        """The placement the mesh was published with, and the hypotheses behind it."""
        pose, scale = self.recon.placement()
        msg = PlacementEstimate(header=header, object_id=self.session.object.object_id,
                                mode=self.recon.config.placement.mode,
                                num_touches=fit.num_touches, pose=matrix_to_pose(pose),
                                scale=float(scale), told_pose=matrix_to_pose(self.recon.pose),
                                told_scale=float(self.recon.scale))
        if self.recon.hypotheses:
            from touchsdf_recon.placement import yaw_spread_deg

            hyps = self.recon.hypotheses
            msg.hypothesis_yaw_deg = [float(math.degrees(h.yaw)) for h in hyps]
            msg.hypothesis_scale = [float(math.exp(h.log_scale)) for h in hyps]
            msg.hypothesis_loss = [float(h.loss) for h in hyps]
            msg.yaw_spread_deg = float(yaw_spread_deg(hyps))
        return msg

    def _marker(self, msg: Reconstruction) -> Marker:
        marker = Marker(ns="touchsdf", id=0, type=Marker.TRIANGLE_LIST, action=Marker.ADD)
        marker.header = msg.header
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = marker.scale.z = 1.0
        marker.color = ColorRGBA(r=0.3, g=0.6, b=0.9, a=1.0)
        vertices = msg.mesh.vertices
        marker.points = [Point(x=vertices[i].x, y=vertices[i].y, z=vertices[i].z)
                         for tri in msg.mesh.triangles for i in tri.vertex_indices]
        return marker

    # ------------------------------------------------------------------------------ services
    def _on_reset(self, _request, response: Trigger.Response) -> Trigger.Response:
        dropped, queued, on_disk = self.session.reset()
        response.success = True
        response.message = (f"cleared {dropped} stored and {queued} queued touches"
                            + (f" and {on_disk} in the session store" if on_disk is not None
                               else ""))
        self.get_logger().warning(f"reset: {response.message}")
        return response

    def _on_suggest_touch(self, request: SuggestTouch.Request,
                          response: SuggestTouch.Response) -> SuggestTouch.Response:
        """The ranked touches of the last fit (computed by the worker, so this is instant)."""
        self.health.count("suggest_requests")
        suggestion, obj = self.session.suggestion, self.session.object
        response.header.frame_id = self.frame_id
        response.header.stamp = self.get_clock().now().to_msg()
        if not self.get_parameter("suggest_touches").value:
            response.success, response.message = False, "suggest_touches is off"
            return response
        if suggestion is None or obj is None:
            response.success, response.message = False, "no fit yet"
            return response
        response.object_id, response.num_touches = obj.object_id, suggestion.num_touches
        if suggestion.num_touches < request.min_touches:
            response.success = False
            response.message = (f"last fit has {suggestion.num_touches} touches, "
                                f"{request.min_touches} wanted: ask again")
            return response
        count = request.max_candidates or self.get_parameter("suggestions").value
        n = min(int(count), len(suggestion.points))
        if n == 0:
            response.success = False
            response.message = "no candidate left on the predicted surface"
            return response
        response.points = [Point(x=float(x), y=float(y), z=float(z))
                           for x, y, z in suggestion.points[:n]]
        response.normals = [Vector3(x=float(x), y=float(y), z=float(z))
                            for x, y, z in suggestion.normals[:n]]
        response.scores = [float(v) for v in suggestion.scores[:n]]
        response.surface_std = [float(v) for v in suggestion.surface_std_m[:n]]
        response.decision_time = float(suggestion.time_s)
        response.success = True
        unit = OBJECTIVE_UNITS[self.recon.config.active_touch.objective]
        pool = " -> ".join(f"{v} {k}" for k, v in suggestion.pool.items())
        response.message = (f"{n} candidates from the fit of {suggestion.num_touches} touches, "
                            f"best {suggestion.scores[0]:.3g} {unit} (pool: {pool})")
        return response

    def _on_reconstruct(self, request: Reconstruct.Request,
                        response: Reconstruct.Response) -> Reconstruct.Response:
        from touchsdf_recon.meshing import write_mesh

        with self.session.lock:
            if self.recon.last_fit is None:
                response.success, response.message = False, "no touches fitted yet"
                return response
            fit = self.recon.last_fit
            try:
                mesh = self.recon.mesh(request.resolution or None, final=True)
            except ValueError as err:
                response.success, response.message = False, str(err)
                return response
            response.reconstruction = self._message(
                fit, mesh, request.resolution or self.recon.config.final_meshing.resolution)
            world = self.recon.to_world(mesh.vertices)
        response.success = not mesh.empty
        response.message = mesh.message or f"{len(mesh.faces)} faces"
        if request.output_path and not mesh.empty:
            try:
                write_mesh(request.output_path, world, mesh.faces)
                response.message += f", written to {request.output_path}"
            except (OSError, ValueError) as err:
                response.success, response.message = False, f"cannot write mesh: {err}"
        return response

    # ------------------------------------------------------------------------------ lifetime
    def _publish_diagnostics(self) -> None:
        self.health.gauge("queue_depth", self.session.queued())
        self.health.gauge("touches", len(self.recon.patches))
        self.health.publish_diagnostics()

    def stop(self) -> None:
        if not self.session.stop(timeout_s=30.0):
            self.get_logger().warning("the fit worker did not end within 30 s of the stop")


def main(argv: list[str] | None = None) -> int:
    return spin_node(ReconNode, "recon_node", num_threads=3, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
