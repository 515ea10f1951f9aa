"""reconstruct_object: one object, N touches, one process, no DDS - the nodes' cores in a loop.

    reconstruct_object --object PATH_OR_SPEC --touches N --seed S --output DIR

Touches the object with the simulated arm (SimSession), turns each contact into a patch
(PatchPredictor, as perception_node), fits and meshes (Reconstructor, as recon_node), and writes
DIR/metrics.json and DIR/mesh.obj (in the input mesh's own frame: a mesh file of any size or
placement is normalised for the model and the result mapped back), plus mesh_normalised.obj and
DIR/touches.npz: where each touch went and how it was chosen (`points` in mesh.obj's frame,
`points_normalised` in mesh_normalised.obj's, `touch_of_point` the touch each point belongs to,
`suggested` whether the touch was recon's suggestion or a random target, `sensor_pose_world` the
sensor pose of each touch in the simulator's world, 4x4, metres).
Metrics are in the normalised object frame (DESIGN.md): CD with 2048, 10000 and 30000 samples, each
beside its floor (two samplings of the true surface), and F-scores at 1 % and 2 % (30000 samples).
``--rotation AXIS:DEG`` turns the object about its normalised frame while the reconstruction still
assumes the canonical pose (the paper's pose sensitivity, appendix Table 3).
``--placement-error POS_M,SCALE_FRAC,YAW_DEG,TILT_DEG`` tells the reconstruction a wrong placement
(drawn from the seed; YAW_DEG may be ``any``), which ``--placement known`` takes as the truth and
``--placement estimate`` as a prior to correct. Either way the mesh is placed in the world with
the placement in use and scored against the true object in its true frame, and metrics.json
carries the placement error before (told_*) and after the fit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from touchsdf_common.cli import interruptible
from touchsdf_common.files import atomic_write_text
from touchsdf_sim.object_args import add_object_options, object_spec, parse_size
from touchsdf_sim.placement_prior import PlacementError, placement_error_of, told_placement

if TYPE_CHECKING:
    from touchsdf_recon.reconstructor import Reconstructor
    from touchsdf_sim.touch import TouchConfig

DEFAULT_CHECKPOINTS = (1, 5, 10, 20, 40)


@dataclass
class RunResult:
    """What one reconstruction produced (metrics.json is its dict)."""

    metrics: dict
    mesh_normalised: tuple[np.ndarray, np.ndarray]
    patches_world: list[np.ndarray] = field(default_factory=list)
    curve: list[dict] = field(default_factory=list)
    # what the gallery draws, all in the normalised frame: ground truth (turned when the object
    # was) and the patches as the reconstruction kept them, in touch order
    truth_normalised: tuple[np.ndarray, np.ndarray] | None = None
    patches_normalised: list[np.ndarray] = field(default_factory=list)
    # 4x4 normalised frame -> the input mesh file's own frame (identity for other specs)
    to_source: np.ndarray = field(default_factory=lambda: np.eye(4))
    # per kept touch, in touch order: a suggestion (True) or a random target; its sensor pose
    touch_suggested: list[bool] = field(default_factory=list)
    sensor_poses_world: list[np.ndarray] = field(default_factory=list)


def parse_rotation(text: str) -> tuple[str, float] | None:
    """'x:5' -> ('x', 5.0); 'none' -> None (the canonical pose)."""
    if text.strip().lower() == "none":
        return None
    axis, sep, degrees = text.partition(":")
    try:
        if not sep or axis not in ("x", "y", "z"):
            raise ValueError
        value = float(degrees)
    except ValueError:
        raise ValueError(f"bad rotation {text!r} (use AXIS:DEG with AXIS x, y or z, e.g. x:5, "
                         "or none)") from None
    if not math.isfinite(value):
        raise ValueError(f"bad rotation {text!r}: the angle must be finite")
    return axis, value


def run(object_spec: str, touches: int, seed: int, *, mode: str = "cnn",
        accessible_only: bool = True, arm: str = "xarm6", checkpoints=DEFAULT_CHECKPOINTS,
        recon_config=None, final_resolution: int | None = None, max_attempts_per_touch: int = 10,
        model_dir: str | None = None, progress: bool = True,
        baselines: bool = False, object_rotation: tuple[str, float] | None = None,
        scale: float | str | None = None, placement: str | None = None,
        placement_error: PlacementError | None = None,
        estimate_tilt: bool | None = None, strategy: str = "random",
        fit_every_touch: bool = False, image_noise_m: float = 0.0,
        segment_contact: bool = True, touch_config: TouchConfig | None = None,
        on_checkpoint: Callable[[Reconstructor, dict], None] | None = None) -> RunResult:
    """Touch, perceive, fit and mesh one object; metrics at each checkpoint touch count.

    ``object_rotation`` (axis, degrees) turns the simulated object and the ground truth the same
    way; the reconstruction is not told. A ``{category}`` in ``recon_config.model_dir`` becomes
    the object's category (one DeepSDF model per category, appendix Table 5). ``scale``: the
    placed size (metres, "native" or None for the scene's 0.2 m). ``placement`` (known |
    estimate; None: the recon config's) and ``placement_error``: what recon is told (above);
    ``estimate_tilt`` (None: the recon config's) frees the tilt in ``estimate``.
    ``strategy``: random targets (TouchSDF's) or ``active`` ones, recon's suggestions from the
    fit of every touch so far (falling back to a random target when none works);
    ``fit_every_touch`` fits after every touch with ``random`` too, as the live graph does,
    so that the two strategies differ only in where they touch. ``image_noise_m``: per-pixel
    noise std of the simulated sensor (metres); ``segment_contact``: perception cuts each map to
    its contact region first (contact_segmentation). ``touch_config``: the simulated touch
    procedure (touchsdf_sim TouchConfig; None: the shipped touch.yaml).
    ``on_checkpoint(recon, entry)`` is called after each checkpoint's fit and metrics (tools
    that study the fit: the Reconstructor as it stands, the curve entry with the truth in
    ``entry["truth"]``, not kept).
    """
    from touchsdf_objects.objects import load_object, rotate_object
    from touchsdf_perception.contact_segmentation import SegmentationConfig
    from touchsdf_perception.predictor import PatchPredictor
    from touchsdf_perception.touch_cnn import shipped_model_dir
    from touchsdf_recon.meshing import normalised_vertices, transform_vertices
    from touchsdf_recon.metrics import mesh_metrics
    from touchsdf_recon.precision import precision_label
    from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
    from touchsdf_sim.session import SimSession, skip_cause
    from touchsdf_sim.touch import STRATEGIES
    from tqdm import tqdm

    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
    started = time.perf_counter()
    times = {"touch_s": 0.0, "perception_s": 0.0, "fit_s": 0.0, "meshing_s": 0.0,
             "metrics_s": 0.0, "decision_s": 0.0}
    truth = load_object(object_spec)
    to_source = np.eye(4) if truth.to_source is None else np.asarray(truth.to_source)
    if object_rotation is not None:
        truth = rotate_object(truth, *object_rotation)
    recon_config = recon_config or ReconConfig.from_yaml()
    if "{category}" in recon_config.model_dir:
        recon_config = dataclasses.replace(
            recon_config, model_dir=recon_config.model_dir.replace("{category}", truth.category))
    session = SimSession(object_spec, seed=seed, arm=arm, accessible_only=accessible_only,
                         object_rotation=object_rotation, scale=scale,
                         image_noise_m=image_noise_m, touch_config=touch_config)
    predictor = PatchPredictor(mode, (model_dir or str(shipped_model_dir())) if mode == "cnn"
                               else None,
                               segmentation=SegmentationConfig(enabled=segment_contact))
    changes = {k: v for k, v in (("mode", placement), ("estimate_tilt", estimate_tilt))
               if v is not None}
    if changes:
        recon_config = dataclasses.replace(recon_config, placement=dataclasses.replace(
            recon_config.placement, **changes))
    recon = Reconstructor(recon_config)
    truth_pose, truth_scale = session.placement.pose, session.placement.scale
    placement_error = placement_error or PlacementError()
    told_pose, told_scale = told_placement(truth_pose, truth_scale, placement_error, seed,
                                           session.placement.object_id,
                                           recon_config.support.table_z_m)
    recon.set_object(told_pose, told_scale)

    def in_true_frame(vertices: np.ndarray) -> np.ndarray:
        """Object-frame vertices placed with recon's placement, in the true normalised frame."""
        return normalised_vertices(recon.to_world(vertices), truth_pose, truth_scale)

    def told_in_true_frame(points: np.ndarray) -> np.ndarray:
        return normalised_vertices(transform_vertices(points, told_pose, told_scale),
                                   truth_pose, truth_scale)

    def placement_metrics() -> dict:
        return placement_error_of(*recon.placement(), truth_pose, truth_scale)
    wanted = sorted({c for c in checkpoints if 0 < c < touches} | {touches})
    result = RunResult(metrics={}, mesh_normalised=(np.zeros((0, 3)), np.zeros((0, 3), int)),
                       to_source=to_source)
    attempts, skipped = 0, {}
    active = {"suggested": 0, "fallback_random": 0}
    pools: list[dict[str, int]] = []  # each decision's candidate counts by stage
    every_touch = fit_every_touch or strategy == "active"
    bar = tqdm(total=touches, desc=f"{object_spec}", unit="touch", disable=not progress,
               leave=False)
    try:
        while len(recon.patches) < touches and attempts < touches * max_attempts_per_touch:
            attempts += 1
            if recon.patches and every_touch and (recon.last_fit is None or
                                                  recon.last_fit.num_touches < len(recon.patches)):
                t0 = time.perf_counter()
                recon.fit()
                times["fit_s"] += time.perf_counter() - t0
            contact = None
            suggested = False
            if strategy == "active" and recon.latent is not None and not session.wants_random():
                suggestion = recon.suggest_touches(session.touch_config.guided_max_candidates)
                times["decision_s"] += suggestion.time_s
                pools.append(suggestion.pool)
                t0 = time.perf_counter()
                contact, reasons = session.touch_suggested(
                    suggestion.points, suggestion.normals, suggestion.surface_std_m)
                times["touch_s"] += time.perf_counter() - t0
                for key, count in reasons.items():
                    skipped[f"suggested: {key}"] = skipped.get(f"suggested: {key}", 0) + count
                active["suggested" if contact is not None else "fallback_random"] += 1
                suggested = contact is not None
            if contact is None:
                t0 = time.perf_counter()
                contact = session.touch()
                times["touch_s"] += time.perf_counter() - t0
            if not contact.ok:
                key = skip_cause(contact.skip_reason)
                skipped[key] = skipped.get(key, 0) + 1
                continue
            t0 = time.perf_counter()
            patch = predictor.predict(contact.penetration_map[None], contact.sensor_pose[None])[0]
            times["perception_s"] += time.perf_counter() - t0
            if len(patch) == 0:
                skipped["empty patch"] = skipped.get("empty patch", 0) + 1
                continue
            try:
                recon.add_patch(contact.touch_id, patch.points_world, patch.normals_world,
                                patch.sdf_offsets, contact.sensor_pose)
            except ValueError as err:
                skipped[str(err)[:40]] = skipped.get(str(err)[:40], 0) + 1
                continue
            result.patches_world.append(patch.points_world)
            result.touch_suggested.append(suggested)
            result.sensor_poses_world.append(np.asarray(contact.sensor_pose, dtype=float))
            bar.update(1)
            if len(recon.patches) in wanted:
                t0 = time.perf_counter()
                fit = recon.fit()
                times["fit_s"] += time.perf_counter() - t0
                final = len(recon.patches) == touches
                t0 = time.perf_counter()
                mesh = recon.mesh(final_resolution, final=True) if final else recon.mesh()
                times["meshing_s"] += time.perf_counter() - t0
                t0 = time.perf_counter()
                vertices = in_true_frame(mesh.vertices)
                m = mesh_metrics(vertices, mesh.faces, truth.vertices, truth.faces, seed)
                times["metrics_s"] += time.perf_counter() - t0
                entry = {"touches": len(recon.patches), **m, "loss": fit.result.loss,
                         "iterations": fit.result.iterations, "fit_time_s": fit.result.time_s,
                         **placement_metrics()}
                if baselines:
                    entry.update(baseline_metrics(recon, truth, seed))
                choice = recon.last_selection
                if choice is not None:  # a hold-out choice among this fit's starts
                    entry.update(start_chosen=choice.chosen, start_by_loss=choice.by_loss)
                if on_checkpoint is not None:
                    on_checkpoint(recon, {**entry, "truth": truth})
                result.curve.append(entry)
                result.mesh_normalised = (vertices, mesh.faces)
                result.metrics = m
    finally:
        bar.close()
        session.close()
    if not recon.patches:
        raise RuntimeError(f"{object_spec}: no touch succeeded in {attempts} attempts "
                           f"({skipped})")
    if len(recon.patches) < touches:  # ran out of attempts: fit what there is
        fit = recon.fit()
        mesh = recon.mesh(final_resolution, final=True)
        vertices = in_true_frame(mesh.vertices)
        result.mesh_normalised = (vertices, mesh.faces)
        result.metrics = mesh_metrics(vertices, mesh.faces, truth.vertices, truth.faces, seed)
        result.curve.append({"touches": len(recon.patches), **result.metrics,
                             "loss": fit.result.loss, "iterations": fit.result.iterations,
                             "fit_time_s": fit.result.time_s, **placement_metrics()})
    result.truth_normalised = (truth.vertices, truth.faces)
    result.patches_normalised = [told_in_true_frame(recon.patches[i].points)
                                 for i in recon.touch_ids]
    axis, degrees = object_rotation or ("none", 0.0)
    told = {f"told_{k}": v for k, v in placement_error_of(
        told_pose, told_scale, truth_pose, truth_scale).items()}
    result.metrics = {
        "object": truth.object_id, "category": truth.category, "seed": seed, "mode": mode,
        "rotation_axis": axis, "rotation_deg": degrees, "strategy": strategy,
        "image_noise_m": image_noise_m, "segment_contact": segment_contact,
        "fit_every_touch": every_touch, **({"active_" + k: v for k, v in active.items()}
                                           if strategy == "active" else {}),
        **({"active_pool_mean": {k: round(float(np.mean([p[k] for p in pools])), 1)
                                 for k in pools[0]}} if pools else {}),
        "placement": recon_config.placement.mode, "placement_error": placement_error.label(),
        **told, **placement_metrics(),
        "deepsdf_model": str(recon_config.resolved_model_dir()),
        # what the fit and the final mesh ran in here: bf16 and float32 results differ by
        # rounding, and a chain of fits carries it along (docs/benchmarks.md, "Precision")
        "fit_precision": precision_label(recon.fit_config.bf16),
        "mesh_precision": precision_label(recon_config.final_meshing.bf16),
        "cnn_model": str(model_dir or shipped_model_dir()) if mode == "cnn" else "",
        "accessible_only": accessible_only, "touches_requested": touches,
        "touches_used": len(recon.patches), "attempts": attempts, "skipped": skipped,
        **result.metrics, "frame": "true normalised object frame (bbox diagonal 1)",
        "curve": result.curve, "time_s": time.perf_counter() - started,
        "times": {k: round(v, 3) for k, v in times.items()},
    }
    return result


def add_placement_options(parser: argparse.ArgumentParser) -> None:
    """--placement and --placement-error (reconstruct_object, evaluate)."""
    parser.add_argument("--placement", choices=("known", "estimate"), default=None,
                        help="known: recon takes the told placement as the truth; estimate: it "
                        "fits position, yaw and size with the shape (default: recon config's, "
                        "known)")
    parser.add_argument("--placement-error", default="none", metavar="POS_M,SCALE_FRAC,YAW,TILT",
                        help="error of the placement recon is told, drawn from the seed, e.g. "
                        "0.02,0.2,any,10 (YAW in deg or 'any', TILT in deg; default none)")
    parser.add_argument("--estimate-tilt", action="store_true", default=None,
                        help="with --placement estimate: the tilt is unknown too (fit it)")


def add_strategy_options(parser: argparse.ArgumentParser) -> None:
    """--strategy and --fit-every-touch (reconstruct_object, evaluate)."""
    from touchsdf_sim.touch import STRATEGIES

    parser.add_argument("--strategy", choices=STRATEGIES, default="random",
                        help="where to touch: random targets (TouchSDF's), or active: where the "
                        "fitted shape is least certain (recon's suggestions, fitting after "
                        "every touch)")
    parser.add_argument("--fit-every-touch", action="store_true",
                        help="fit after every touch (as the live graph does) instead of only at "
                        "the reported touch counts; implied by --strategy active")
    parser.add_argument("--touch-config", default=None, metavar="YAML",
                        help="the simulated touch procedure: a touch.yaml whose `touch:` keys "
                        "replace the shipped ones (e.g. active_random_every; default: shipped)")


def add_sensor_options(parser: argparse.ArgumentParser) -> None:
    """--image-noise-mm and --no-segmentation (reconstruct_object, evaluate)."""
    parser.add_argument("--image-noise-mm", type=float, default=0.0,
                        help="std of the Gaussian noise on every pixel of the simulated "
                        "penetration maps, millimetres (0..5; default 0: clean)")
    parser.add_argument("--no-segmentation", dest="segment_contact", action="store_false",
                        help="give perception the maps as they are, without cutting them to "
                        "their contact region first")


def add_session_options(parser: argparse.ArgumentParser) -> None:
    """The options reconstruct_object and evaluate share: placement, strategy, sensor, object."""
    add_placement_options(parser)
    add_strategy_options(parser)
    add_sensor_options(parser)
    add_object_options(parser)


def touch_config(args: argparse.Namespace) -> TouchConfig | None:
    """--touch-config as a TouchConfig (None: the shipped one); errors name the file."""
    from touchsdf_sim.touch import TouchConfig

    return None if args.touch_config is None else TouchConfig.from_yaml(args.touch_config)


def image_noise_m(args: argparse.Namespace) -> float:
    """--image-noise-mm in metres; ValueError outside 0..5 mm."""
    if not (math.isfinite(args.image_noise_mm) and 0.0 <= args.image_noise_mm <= 5.0):
        raise ValueError(f"--image-noise-mm must be 0..5, got {args.image_noise_mm}")
    return args.image_noise_mm * 1e-3


def baseline_metrics(recon, truth, seed: int) -> dict:
    """The baselines of touchsdf_recon.baselines on the touches so far, flattened for a CSV."""
    from touchsdf_recon import baselines as b

    points = np.concatenate([p.points for p in recon.patches.values()])
    out = {}
    for name, m in (("points", b.points_metrics(points, truth.vertices, truth.faces, seed)),
                    ("convex_hull", b.convex_hull_metrics(points, truth.vertices, truth.faces,
                                                          seed)),
                    ("nearest_training_shape",
                     b.nearest_shape_metrics(recon, truth.vertices, truth.faces, seed))):
        for key, value in m.items():
            out[f"{name}_{key}"] = value
    return out


def _in_source_frame(result: RunResult, points: np.ndarray) -> np.ndarray:
    """Points of the normalised frame in the input mesh file's own frame (mesh.obj's)."""
    return points @ result.to_source[:3, :3].T + result.to_source[:3, 3]


def write_outputs(result: RunResult, output: Path) -> None:
    from touchsdf_recon.meshing import write_mesh

    output.mkdir(parents=True, exist_ok=True)
    vertices, faces = result.mesh_normalised
    if len(faces):
        write_mesh(output / "mesh.obj", _in_source_frame(result, vertices), faces)
        write_mesh(output / "mesh_normalised.obj", vertices, faces)
    if result.patches_normalised and len(result.patches_normalised) == len(result.touch_suggested):
        points = np.concatenate(result.patches_normalised)
        np.savez_compressed(
            output / "touches.npz", points_normalised=points,
            points=_in_source_frame(result, points),
            touch_of_point=np.repeat(np.arange(len(result.patches_normalised)),
                                     [len(p) for p in result.patches_normalised]),
            suggested=np.array(result.touch_suggested, dtype=bool),
            sensor_pose_world=np.stack(result.sensor_poses_world))
    # written last: its presence means the run is complete
    atomic_write_text(output / "metrics.json",
                      json.dumps(_jsonable(result.metrics), indent=1) + "\n")


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no inf/NaN (an empty mesh)
    if isinstance(value, (np.floating, np.integer)):
        return _jsonable(value.item())
    return value


@interruptible("reconstruct_object", "no outputs were written")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reconstruct_object", description=__doc__.split("\n\n")[0])
    parser.add_argument("--object", required=True, help="spec (mug:1003, pybullet:duck) or a mesh file")
    parser.add_argument("--touches", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", required=True, type=Path)
    parser.add_argument("--mode", choices=("cnn", "analytic", "flat_disc"), default="cnn",
                        help="how tactile images become patches (as perception_node)")
    parser.add_argument("--whole-surface", action="store_true",
                        help="touch anywhere (floating sensor) instead of arm-accessible regions")
    parser.add_argument("--arm", default="xarm6")
    parser.add_argument("--resolution", type=int, default=None, help="final mesh grid (256)")
    parser.add_argument("--recon-config", default=None, help="recon YAML (default: shipped)")
    parser.add_argument("--model-dir", default=None, help="CNN folder (default: shipped)")
    parser.add_argument("--deepsdf-dir", default=None,
                        help="DeepSDF model folder, e.g. a train_deepsdf experiment (default: the "
                        "recon config's, the shipped model)")
    parser.add_argument("--rotation", default="none",
                        help="AXIS:DEG: turn the object about its normalised x, y or z axis "
                        "(the reconstruction still assumes the canonical pose)")
    add_session_options(parser)
    args = parser.parse_args(argv)
    try:
        noise_m = image_noise_m(args)
        if args.touches < 1:
            raise ValueError("--touches must be >= 1")
        rotation = parse_rotation(args.rotation)
        placement_error = PlacementError.parse(args.placement_error)
        spec = object_spec(args.object, args)
        size = parse_size(args.size)
        touch = touch_config(args)
    except ValueError as err:
        print(f"reconstruct_object: error: {err}", file=sys.stderr)
        return 2
    try:
        from touchsdf_recon.reconstructor import ReconConfig

        config = ReconConfig.from_yaml(args.recon_config)
        if args.deepsdf_dir:
            config = dataclasses.replace(config, model_dir=args.deepsdf_dir)
        result = run(spec, args.touches, args.seed, mode=args.mode,
                     accessible_only=not args.whole_surface,
                     arm="none" if args.whole_surface else args.arm, recon_config=config,
                     final_resolution=args.resolution, model_dir=args.model_dir,
                     object_rotation=rotation, scale=size, placement=args.placement,
                     placement_error=placement_error, estimate_tilt=args.estimate_tilt,
                     strategy=args.strategy, fit_every_touch=args.fit_every_touch,
                     image_noise_m=noise_m, segment_contact=args.segment_contact,
                     touch_config=touch)
        write_outputs(result, args.output)
    except (ValueError, RuntimeError, OSError) as err:
        print(f"reconstruct_object: error: {err}", file=sys.stderr)
        return 1
    m = result.metrics
    print(f"{m['object']}: {m['touches_used']} touches, CD30k {m['chamfer_distance_30k']:.5f} "
          f"(floor {m['chamfer_floor_30k']:.5f}), F@1% {m['fscore_1pct']:.3f}, CD 2048 "
          f"{m['chamfer_distance']:.5f} (floor {m['chamfer_floor']:.5f}), {m['time_s']:.1f} s "
          f"-> {args.output}/metrics.json")
    if m["placement"] == "estimate" or not placement_error.is_zero:
        print(f"  placement {m['placement']}: told off by "
              f"{m['told_placement_position_error_mm']:.1f} mm, "
              f"{m['told_placement_scale_error_pct']:+.1f} %, "
              f"yaw {m['told_placement_yaw_error_deg']:.0f} deg; in use off by "
              f"{m['placement_position_error_mm']:.1f} mm, {m['placement_scale_error_pct']:+.1f} %, "
              f"yaw {m['placement_yaw_error_deg']:.0f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
