"""bringup: start the graph (sim, perception, recon, recorder) as processes and run one session.

    bringup [--object mug:1003] [--touches 20] [--rate 2] [--seed 0] [--output out]

Each node starts exactly as `ros2 run` would (from the install tree) with the parameter files in
touchsdf_bringup's config/, in namespace /touchsdf; their logs stream here with a [node] prefix.
The session ends when the reconstruction has used every touch: the final mesh is requested from
recon's `reconstruct` service, the recorder is stopped (bag complete), and OUTPUT gets mesh.obj,
mesh.ply, reconstruction.png, cd_vs_touches.png, metrics.json and bag/. Exits non-zero if a node
dies or the session times out; Ctrl-C ends every process.
``--placement estimate`` runs the graph as a real deployment would: sim publishes only a prior
placement (off by ``--placement-error``) and no ground truth, recon estimates the placement, and
the truth reaches nobody but this evaluation (OUTPUT/truth.json), which scores the world-frame mesh
against the true object in its true frame.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
from touchsdf_sim.object_args import add_object_options, parse_size

from touchsdf_bringup.processes import NodeSpec, ProcessGroup, share_file
from touchsdf_bringup.spinner import BackgroundSpinner

DEFAULT_OBJECT = "mug:1003"  # a procedural mug never used in training (instances >= 1000)


def graph_specs(args, output: Path) -> list[NodeSpec]:
    """The processes of a live session, in start order (also what the launch file names)."""
    config = lambda name: share_file("touchsdf_bringup", "config", name)  # noqa: E731
    specs = [
        NodeSpec("touchsdf_recon", "recon_node", "recon", params_file=config("recon.yaml"),
                 params={**({"model_dir": args.model_dir} if args.model_dir else {}),
                         **({"placement": args.placement}
                            if getattr(args, "placement", None) else {})}),
        NodeSpec("touchsdf_perception", "perception_node", "perception",
                 params_file=config("perception.yaml"),
                 params={"mode": args.mode} if args.mode else {}),
    ]
    waiting = 1
    driver_style = getattr(args, "driver_style", False)
    if driver_style:  # the sensor's streams go through the bridge, as a real driver's would
        specs.append(NodeSpec("touchsdf_perception", "tactile_bridge", "bridge",
                              params_file=config("bridge.yaml")))
    if not args.no_record:
        specs.append(NodeSpec("touchsdf_bringup", "bag_record", "recorder", namespace="",
                              args=["--output", str(output / "bag"), "--topics",
                                    *args.record_topics],
                              is_tool=True))
        # perception (or the bridge) and the recorder must hear every touch
        waiting = 2 if not driver_style or "tactile/raw" in args.record_topics else 1
    specs.append(NodeSpec("touchsdf_sim", "sim_node", "sim", params_file=config("sim.yaml"),
                          params={"object": args.object, "num_touches": args.touches,
                                  "rate_hz": args.rate, "seed": args.seed,
                                  "wait_for_subscribers": waiting, **size_params(args),
                                  **placement_params(args, output),
                                  **({"strategy": args.strategy}
                                     if getattr(args, "strategy", "random") != "random"
                                     else {}),
                                  **({"output": "driver"} if driver_style else {}),
                                  **({"image_noise_m": args.image_noise_mm * 1e-3}
                                     if getattr(args, "image_noise_mm", 0.0) else {})}))
    return specs


def placement_params(args: argparse.Namespace, output: Path) -> dict:
    """sim_node parameters of ``--placement estimate`` (the prior it publishes, the truth file)."""
    if getattr(args, "placement", None) != "estimate":
        return {}
    return {"placement": "estimate", "placement_error": args.placement_error,
            "truth_file": str(output / "truth.json")}


def size_params(args: argparse.Namespace) -> dict:
    """sim_node parameters of ``--up-axis`` and ``--size`` (only those given)."""
    params: dict = {}
    if getattr(args, "up_axis", None):
        params["up_axis"] = args.up_axis
    size = parse_size(getattr(args, "size", None))
    if size == "native":
        params["native_size"] = True
    elif size is not None:
        params["scale"] = size
    return params


class SessionProbe:
    """A node of our own that watches the session and asks recon for the final mesh."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions
        from touchsdf_msgs_py import topics as t

        from touchsdf_msgs.msg import LocalSurface, ObjectInfo, PlacementEstimate, Reconstruction

        # rclpy's own handlers would swallow SIGINT/SIGTERM (only its context would end, and the
        # session loop would wait for --timeout): main() turns both into KeyboardInterrupt.
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("bringup", namespace=t.NAMESPACE)
        self.lock = threading.Lock()
        self.reconstructions: list = []
        self.patches: list = []
        self.object = None
        self.placement = None
        self.node.create_subscription(Reconstruction, t.RECONSTRUCTION, self._on_recon,
                                      t.RECONSTRUCTION_QOS)
        self.node.create_subscription(PlacementEstimate, t.PLACEMENT, self._on_placement,
                                      t.PLACEMENT_QOS)
        self.node.create_subscription(LocalSurface, t.LOCAL_SURFACE, self._on_patch,
                                      t.LOCAL_SURFACE_QOS)
        self.node.create_subscription(ObjectInfo, t.OBJECT, self._on_object, t.OBJECT_QOS)
        self.spinner = BackgroundSpinner(self.node)

    def _on_recon(self, msg) -> None:
        with self.lock:
            self.reconstructions.append(msg)

    def _on_patch(self, msg) -> None:
        with self.lock:
            self.patches.append(msg)

    def _on_object(self, msg) -> None:
        with self.lock:
            self.object = msg

    def _on_placement(self, msg) -> None:
        with self.lock:
            self.placement = msg

    def touches_reconstructed(self) -> int:
        with self.lock:
            return max((r.num_touches for r in self.reconstructions), default=0)

    def final_mesh(self, resolution: int, output_path: Path, timeout_s: float):
        from touchsdf_msgs.srv import Reconstruct

        client = self.node.create_client(Reconstruct, "reconstruct")
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError("recon's reconstruct service did not appear")
        future = client.call_async(Reconstruct.Request(resolution=resolution,
                                                       output_path=str(output_path)))
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError("reconstruct service did not answer")
            time.sleep(0.05)
        return future.result()

    def close(self) -> None:
        self.spinner.close()


def write_results(probe: SessionProbe, final, output: Path, args, wall_s: float) -> dict:
    """mesh.ply, pictures and metrics.json from what the session produced."""
    from touchsdf_msgs_py import mesh_to_arrays, pointcloud2_to_array, pose_to_matrix
    from touchsdf_recon.ground_truth import load_ground_truth
    from touchsdf_recon.meshing import normalised_vertices, write_mesh

    from touchsdf_bringup.figures import cd_curve_figure, reconstruction_figure

    recon = final.reconstruction
    vertices, faces = mesh_to_arrays(recon.mesh)
    write_mesh(output / "mesh.ply", vertices, faces)
    info = probe.object
    pose, scale, truth_uri = pose_to_matrix(info.pose), info.scale, info.mesh_uri
    truth_file = output / "truth.json"
    placement_metrics: dict = {}
    if getattr(args, "placement", None) == "estimate":  # the truth only the sim and we know
        from touchsdf_sim.placement_prior import placement_error_of

        true = json.loads(truth_file.read_text())
        pose, scale, truth_uri = np.asarray(true["pose"]), float(true["scale"]), true["mesh_uri"]
        with probe.lock:
            estimate = probe.placement
        if estimate is not None:
            placement_metrics = {
                "placement": estimate.mode,
                **placement_error_of(pose_to_matrix(estimate.pose), estimate.scale, pose, scale),
                **{f"told_{k}": v for k, v in placement_error_of(
                    pose_to_matrix(estimate.told_pose), estimate.told_scale, pose,
                    scale).items()},
                "yaw_spread_deg": estimate.yaw_spread_deg}

    def normalised(points):
        return normalised_vertices(points, pose, scale)

    with probe.lock:
        recons = sorted(probe.reconstructions, key=lambda r: r.num_touches)
        patches = sorted(probe.patches, key=lambda p: p.touch_id)
    truth = load_ground_truth(truth_uri, roots=None)  # this session's own truth file
    patch_points = [normalised(pointcloud2_to_array(p.points, ("x", "y", "z"))) for p in patches]
    cd = recon.chamfer_distance if math.isfinite(recon.chamfer_distance) else None
    final_metrics: dict = {}
    if truth is not None:  # the headline set on the final mesh: CD 2k/10k/30k with floors, F
        from touchsdf_recon.metrics import mesh_metrics

        final_metrics = {k: _finite(v) for k, v in
                         mesh_metrics(normalised(vertices), faces, *truth).items()}
        cd = final_metrics["chamfer_distance"]
    if truth is not None:
        reconstruction_figure(output / "reconstruction.png", truth, patch_points,
                              (normalised(vertices), faces),
                              f"{info.object_id}: {recon.num_touches} touches", cd)
    curve = [(r.num_touches, r.chamfer_distance) for r in recons
             if math.isfinite(r.chamfer_distance)]
    if curve:
        cd_curve_figure(output / "cd_vs_touches.png", [c[0] for c in curve],
                        [c[1] for c in curve], f"{info.object_id} (live meshes, 128^3)")
    metrics = {
        "object": info.object_id, "category": info.category, "touches_used": recon.num_touches,
        "chamfer_distance": cd, "fscore_1pct": _finite(recon.fscore_1pct), **final_metrics,
        **placement_metrics, "final_mesh_resolution": recon.mesh_resolution,
        "frame": "normalised object frame (bbox diagonal 1); chamfer_distance: 2048 samples, "
                 "_10k/_30k: 10000/30000; chamfer_floor*: two samplings of the truth; curve: "
                 "the live meshes (128^3), 2048 samples",
        "curve": [{"touches": r.num_touches, "chamfer_distance": _finite(r.chamfer_distance),
                   "fscore_1pct": _finite(r.fscore_1pct), "loss": r.loss,
                   "iterations": r.iterations, "fit_time_s": r.optimisation_time,
                   "meshing_time_s": r.meshing_time} for r in recons],
        "times": {
            "session_wall_s": round(wall_s, 2),
            "perception_per_touch_s": _mean([p.inference_time for p in patches]),
            "fit_per_update_s": _mean([r.optimisation_time for r in recons]),
            "live_meshing_per_update_s": _mean([r.meshing_time for r in recons]),
            "final_meshing_s": recon.meshing_time,
        },
        "settings": {"touches": args.touches, "rate_hz": args.rate, "seed": args.seed,
                     "mode": perception_mode(args),
                     **({"driver_style": True} if getattr(args, "driver_style", False) else {}),
                     **({"image_noise_mm": args.image_noise_mm}
                        if getattr(args, "image_noise_mm", 0.0) else {})},
    }
    (output / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics


def perception_mode(args) -> str:
    """The perception mode of the session: --mode, else what config/perception.yaml says."""
    if args.mode:
        return args.mode
    import yaml

    params = yaml.safe_load(share_file("touchsdf_bringup", "config", "perception.yaml").read_text())
    return params["/**"]["ros__parameters"]["mode"]


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _mean(values: list[float]) -> float | None:
    return round(float(np.mean(values)), 4) if values else None


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The session's options from the command line (what main() and the launch-file test read),
    with the defaults filled in; no value checks beyond argparse's (main() does those)."""
    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.split("\n\n")[0])
    parser.add_argument("--object", default=DEFAULT_OBJECT)
    parser.add_argument("--touches", type=int, default=20)
    parser.add_argument("--rate", type=float, default=2.0, help="touches per second")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mode", choices=("cnn", "analytic", "flat_disc"), default=None,
                        help="perception mode (default: config/perception.yaml)")
    parser.add_argument("--model-dir", default=None, help="DeepSDF model folder (recon_node)")
    parser.add_argument("--output", type=Path, default=Path("out"))
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    parser.add_argument("--record-topics", nargs="+", default=None,
                        help="topics the session bag records (relative to /touchsdf; default: "
                        "tactile object local_surface reconstruction, and with --driver-style "
                        "also tactile/raw tactile/pose)")
    parser.add_argument("--resolution", type=int, default=256, help="final mesh grid")
    parser.add_argument("--timeout", type=float, default=600.0, help="session limit, seconds")
    parser.add_argument("--quiet", action="store_true", help="do not echo node logs")
    parser.add_argument("--placement", choices=("known", "estimate"), default=None,
                        help="estimate: sim publishes only a prior placement (--placement-error) "
                        "and recon estimates it (default: the configs', known)")
    parser.add_argument("--placement-error", default="0.02,0.2,any,0",
                        metavar="POS_M,SCALE_FRAC,YAW,TILT",
                        help="with --placement estimate: error of the prior sim publishes")
    from touchsdf_sim.touch import STRATEGIES

    parser.add_argument("--strategy", choices=STRATEGIES, default="random",
                        help="where sim touches: random targets, or active: where recon's shape "
                        "is least certain (its suggest_touch service)")
    parser.add_argument("--driver-style", action="store_true",
                        help="sim publishes only what a real driver would (Image on tactile/raw "
                        "+ PoseStamped on tactile/pose) and tactile_bridge makes the touches")
    parser.add_argument("--image-noise-mm", type=float, default=0.0,
                        help="std of the noise on every pixel of the simulated tactile images, mm")
    add_object_options(parser)
    args = parser.parse_args(argv)
    if args.record_topics is None:
        args.record_topics = ["tactile", "object", "local_surface", "reconstruction"] + (
            ["tactile/raw", "tactile/pose"] if args.driver_style else [])
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    from touchsdf_bringup.reconstruct_object import image_noise_m

    try:
        image_noise_m(args)  # the one check of the value (reconstruct_object, evaluate)
    except ValueError as err:
        print(f"bringup: error: {err}", file=sys.stderr)
        return 2
    if args.touches < 1 or args.rate <= 0:
        print("bringup: error: --touches must be >= 1 and --rate > 0", file=sys.stderr)
        return 2
    try:
        size_params(args)
        from touchsdf_sim.placement_prior import PlacementError

        PlacementError.parse(args.placement_error)
    except ValueError as err:
        print(f"bringup: error: {err}", file=sys.stderr)
        return 2
    output = args.output.resolve()
    output.mkdir(parents=True, exist_ok=True)
    if (output / "bag").exists():
        shutil.rmtree(output / "bag")
    (output / "logs").mkdir(exist_ok=True)

    group = ProcessGroup(log_dir=output / "logs", echo=not args.quiet)
    probe, code, started = None, 0, time.monotonic()

    def interrupted(signum, frame):  # SIGINT and SIGTERM end the session alike
        raise KeyboardInterrupt

    try:
        probe = SessionProbe()
        for sig in (signal.SIGINT, signal.SIGTERM):  # after rclpy.init, which resets them
            signal.signal(sig, interrupted)
        for spec in graph_specs(args, output):
            group.start(spec)
        deadline = started + args.timeout
        while probe.touches_reconstructed() < args.touches:
            dead = group.failed()
            if dead:
                raise RuntimeError(", ".join(f"{n} exited with code {c}" for n, c in dead))
            if time.monotonic() > deadline:
                raise TimeoutError(f"only {probe.touches_reconstructed()}/{args.touches} "
                                   f"touches reconstructed after {args.timeout:.0f} s")
            time.sleep(0.2)
        final = probe.final_mesh(args.resolution, output / "mesh.obj", timeout_s=120.0)
        if not final.success:
            raise RuntimeError(f"final reconstruction failed: {final.message}")
        wall = time.monotonic() - started
        codes = group.stop()
        bad = {n: c for n, c in codes.items() if c not in (0, -2)}
        if bad:
            print(f"bringup: warning: unclean exits {bad}", file=sys.stderr)
        metrics = write_results(probe, final, output, args, wall)
        cd30k, f1 = metrics.get("chamfer_distance_30k"), metrics.get("fscore_1pct")
        print(f"\nbringup: {metrics['object']}, {metrics['touches_used']} touches, "
              + (f"CD30k {cd30k:.5f}, F@1% {f1:.3f}, " if cd30k is not None else "")
              + f"{wall:.1f} s\n  mesh      {output / 'mesh.obj'} (+ mesh.ply)\n"
              f"  picture   {output / 'reconstruction.png'}\n"
              f"  curve     {output / 'cd_vs_touches.png'}\n"
              f"  metrics   {output / 'metrics.json'}\n"
              + ("" if args.no_record else f"  bag       {output / 'bag'}\n")
              + f"  logs      {output / 'logs'}/", flush=True)
    except KeyboardInterrupt:
        print("bringup: interrupted: stopping every node (no results written)", file=sys.stderr,
              flush=True)
        code = 0  # a requested stop is a clean end (as every node's); no results claim success
    except (RuntimeError, TimeoutError, ValueError) as err:
        print(f"bringup: error: {err}", file=sys.stderr)
        code = 1
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # a second signal must not cut the stop short
            signal.signal(sig, signal.SIG_IGN)
        group.stop()
        if probe is not None:
            probe.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
