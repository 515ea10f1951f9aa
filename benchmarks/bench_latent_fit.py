"""Test-time latent fit speed: 20 simulated touches from scratch, then one more touch warm-started.

Goals (2 CPU cores, cpu decoder): full fit < 10 s, warm-started incremental update < 2 s.
Touches are simulated geometrically in the normalised frame (no tactile sim, no CNN): a
touch is a disc of the true surface around a random surface point (radius --patch-radius),
giving 100 surface points (sdf 0) and 100 each at +-offset along the normal, 300 points.
The model card's cpu recipe is run side by side with the paper's recipe (lr 5e-4, 1000
iterations, all points, float32). Quality: CD (2048 samples) of the 128^3 mesh vs the object.
Placement (issue #13): the same touches placed in the world and fitted by the reconstruction
core twice, side by side: told the true placement (known), and told one off by --placement-error
(default 2 cm, 20 %, any yaw) with placement: estimate; then one more touch with each (a warm
update). Goal: the estimate fit at most 2x the known one; CD30k / F@1% scored in the true frame.
Active touch (issue #14): after the known-placement fit of the same touches, the decision of
where to touch next (shape uncertainty + candidate scoring, Reconstructor.suggest_touches),
timed beside the fit it follows, with each objective (active_touch.objective: the expected
information, the surface variance removed). Goal: at most 1 s on 2 cores.
Cold restart with training-code starts (recon.yaml cold_restarts + training_code_starts: 3):
the warm update plus the cold start and the 3 best training codes as separate fits, side by
side with the same starts in one batched fit (latent_fit.fit_latents); same best loss expected.
Precision (bf16: auto, precision.py): the cpu recipe's full fit and a 128^3 mesh in bf16 autocast
and in float32, side by side, and which one `auto` picks on this CPU.
Subnormal weights (decoder.freeze_for_inference): the float32 full fit and mesh with the trained
weights' subnormals kept and flushed to zero, side by side: the same latent code, the time.
Run:  python benchmarks/bench_latent_fit.py [--object mug:1003] [--touches 20] [--threads 2]
      [--skip-paper] [--only precision subnormals restarts placement decision]
      [--compare-config ablations YAML: the placement block also runs known and estimate with it]
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

# OpenMP threads that spin-wait at barriers stall when the 2 cores are shared (see
# touchsdf_common/threads.py); must be set before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
ROOT = Path(__file__).resolve().parents[1]
for pkg in ("touchsdf_msgs", "touchsdf_recon", "touchsdf_sim"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from touchsdf_recon.config_io import dataclass_from_dict  # noqa: E402
from touchsdf_recon.decoder import freeze_for_inference  # noqa: E402
from touchsdf_recon.latent_fit import FitConfig, Start, best_codes, fit_latent, fit_latents  # noqa: E402,E501
from touchsdf_recon.meshing import MeshingConfig, mesh_decoder, normalised_vertices  # noqa: E402
from touchsdf_recon.metrics import mesh_metrics  # noqa: E402
from touchsdf_recon.model_io import load_decoder, load_latents  # noqa: E402

DEFAULT_MODEL = ROOT / "src" / "touchsdf_recon" / "models" / "deepsdf_cpu"
PAPER = FitConfig()  # lr 5e-4, 1000 iterations, all points, no early stop


def simulate_touches(vertices, faces, n_touches, seed, patch_radius=0.04, per_touch=100,
                     offset=0.005):
    """List of (points (3*per_touch, 3), sdf (3*per_touch,), centre (3,), normal (3,)) touches
    on the true surface (normalised frame; centre and normal: where the sensor pressed)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    rng = np.random.default_rng(seed)
    dense, face_idx = trimesh.sample.sample_surface(mesh, 200000, seed=int(rng.integers(2**31)))
    normals = mesh.face_normals[face_idx]
    touches = []
    for _ in range(n_touches):
        centre = dense[rng.integers(len(dense))]
        near = np.flatnonzero(np.linalg.norm(dense - centre, axis=1) < patch_radius)
        pick = rng.choice(near, size=per_touch, replace=len(near) < per_touch)
        p, n = dense[pick], normals[pick]
        pts = np.concatenate([p, p + offset * n, p - offset * n])
        sdf = np.concatenate([np.zeros(per_touch), np.full(per_touch, offset),
                              np.full(per_touch, -offset)])
        touches.append((pts.astype(np.float32), sdf.astype(np.float32), centre,
                        normals[near[np.argmin(np.linalg.norm(dense[near] - centre, axis=1))]]))
    return touches


def sensor_poses_world(touches, vertices, faces, pose, scale, press_m=0.002):
    """The sensor frame (4x4, world) at each touch, pressed press_m into the surface along its
    normal (tactip.py: sensor z = -n); None where the sensor's free region (sensor_free_space.py)
    would reach into the object (a touch a real arm could not make): such a touch gives no free
    space, as a touch without a pose."""
    from touchsdf_common.tactip import TacTipGeometry
    from touchsdf_recon.sdf_data import signed_distance
    from touchsdf_recon.sensor_free_space import SensorFreeSpace, sensor_free_samples

    geometry = TacTipGeometry.from_yaml()
    local, _ = sensor_free_samples(geometry, SensorFreeSpace(), np.random.default_rng(0))
    poses = []
    for _, _, centre, normal in touches:
        n = pose[:3, :3] @ normal
        n /= np.linalg.norm(n)
        z = -n
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        frame = np.eye(4)
        frame[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        frame[:3, 3] = scale * pose[:3, :3] @ centre + pose[:3, 3] + (
            geometry.skin_radius_m - press_m) * n
        world = local @ frame[:3, :3].T + frame[:3, 3]
        inside = signed_distance((world - pose[:3, 3]) @ pose[:3, :3] / scale, vertices, faces)
        poses.append(frame if inside.min() >= 0 else None)
    return poses


def _stack(touches):
    return np.concatenate([t[0] for t in touches]), np.concatenate([t[1] for t in touches])


BLOCKS = ("precision", "subnormals", "restarts", "placement", "decision")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(DEFAULT_MODEL))
    parser.add_argument("--object", default="mug:1003", help="object spec (unseen: >= 1000)")
    parser.add_argument("--touches", type=int, default=20)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-paper", action="store_true", help="skip the paper recipe")
    parser.add_argument("--only", nargs="+", choices=BLOCKS, default=list(BLOCKS),
                        help="run only these blocks after the cpu-recipe fits (default: all)")
    parser.add_argument("--compare-config", default=None, metavar="YAML",
                        help="placement block: also the known and the estimate fit with this "
                        "recon YAML (e.g. an ablation), side by side")
    parser.add_argument("--placement-error", default="0.02,0.2,any,0",
                        help="told placement error of the estimate run (POS_M,SCALE,YAW,TILT)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        decoder, card = load_decoder(args.model)
        latents, _ = load_latents(args.model)
        from touchsdf_objects.objects import load_object

        obj = load_object(args.object)
    except (ValueError, ImportError) as exc:
        print(f"bench_latent_fit: error: {exc}", file=sys.stderr)
        return 1
    decoder = freeze_for_inference(decoder)
    mean_latent = latents.mean(0)
    cpu = dataclass_from_dict(FitConfig, card.get("latent_fit", {}), "card.json:latent_fit")
    touches = simulate_touches(obj.vertices, obj.faces, args.touches + 1, args.seed)
    pts, sdf = _stack(touches[: args.touches])
    more_pts, more_sdf = _stack(touches)
    mesh_cfg = MeshingConfig(resolution=128, coarse_resolution=16, bf16=cpu.bf16)
    print(f"{args.object}: {args.touches} touches, {len(pts)} points; "
          f"{torch.get_num_threads()} threads; decoder width {decoder.config.hidden_width}")

    def report(name, res):
        mesh = mesh_decoder(decoder, res.latent, mesh_cfg)
        cd = mesh_metrics(mesh.vertices, mesh.faces, obj.vertices, obj.faces)["chamfer_distance"]
        print(f"{name:>34}: {res.time_s:6.2f} s, {res.iterations:4d} iterations, "
              f"loss {res.loss:.5f}, CD {cd:.5f}", flush=True)
        return cd

    fit_latent(decoder, pts[:256], sdf[:256], replace(cpu, max_iterations=5),
               mean_latent=mean_latent)  # warm-up (oneDNN kernels)
    t_cpu = fit_latent(decoder, pts, sdf, cpu, mean_latent=mean_latent)
    report("full fit, cpu recipe", t_cpu)
    inc = fit_latent(decoder, more_pts, more_sdf, cpu, init_latent=t_cpu.latent)
    report("+1 touch warm start, cpu recipe", inc)
    cold = fit_latent(decoder, more_pts, more_sdf, cpu, mean_latent=mean_latent)
    report("+1 touch cold start, cpu recipe", cold)
    if not args.skip_paper:
        paper = fit_latent(decoder, pts, sdf, PAPER, mean_latent=mean_latent)
        report("full fit, paper recipe", paper)
        print(f"cpu recipe vs paper recipe: {paper.time_s / t_cpu.time_s:.1f}x faster")
    print(f"goals: full fit {t_cpu.time_s:.2f} s (< 10 s), incremental {inc.time_s:.2f} s (< 2 s); "
          f"warm vs cold start {cold.time_s / inc.time_s:.1f}x faster")
    blocks = {
        "precision": lambda: bench_precision(decoder, cpu, pts, sdf, mean_latent, mesh_cfg),
        "subnormals": lambda: bench_subnormals(args, cpu, pts, sdf, mean_latent, mesh_cfg),
        "restarts": lambda: bench_restarts(decoder, latents, cpu, more_pts, more_sdf,
                                           t_cpu.latent),
        "placement": lambda: bench_placement(args, obj, touches),
        "decision": lambda: bench_decision(args, touches),
    }
    for name in BLOCKS:
        if name in args.only:
            blocks[name]()
    return 0


def bench_precision(decoder, cpu, pts, sdf, mean_latent, mesh_cfg) -> None:
    """The same fit and mesh in bf16 autocast and in float32: what ``bf16: auto`` decides."""
    from touchsdf_recon.precision import native_bf16, precision_label

    times = {}
    for bf16 in (True, False):
        res = fit_latent(decoder, pts, sdf, replace(cpu, bf16=bf16), mean_latent=mean_latent)
        mesh = mesh_decoder(decoder, res.latent, replace(mesh_cfg, bf16=bf16))
        times[bf16] = (res.time_s, mesh.time_s)
        label = "bf16 autocast" if bf16 else "float32"
        print(f"{f'full fit + 128^3 mesh, {label}':>34}: {res.time_s:6.2f} s fit, "
              f"{mesh.time_s:5.2f} s mesh, {res.iterations:4d} iterations, loss {res.loss:.5f}",
              flush=True)
    print(f"bf16 vs float32: fit {times[True][0] / times[False][0]:.2f}x, mesh "
          f"{times[True][1] / times[False][1]:.2f}x the time; this CPU has bf16 matrix units: "
          f"{native_bf16()}, so bf16: auto runs {precision_label('auto')}")


def bench_subnormals(args, cpu, pts, sdf, mean_latent, mesh_cfg) -> None:
    """The float32 fit and mesh with the trained weights' subnormals kept vs flushed to zero
    (freeze_for_inference flushes them: bit-identical results, faster products on CPUs)."""
    runs = {}
    fp32 = replace(cpu, bf16=False)
    for flush in (False, True):  # a fresh copy each: freezing flushes in place
        decoder, _ = load_decoder(args.model)
        decoder = freeze_for_inference(decoder, flush_subnormals=flush)
        res = fit_latent(decoder, pts, sdf, fp32, mean_latent=mean_latent)
        mesh = mesh_decoder(decoder, res.latent, replace(mesh_cfg, bf16=False))
        runs[flush] = (res, mesh)
        label = "flushed" if flush else "kept"
        print(f"{f'float32 fit + mesh, subnormals {label}':>34}: {res.time_s:6.2f} s fit, "
              f"{mesh.time_s:5.2f} s mesh, {res.iterations:4d} iterations, loss {res.loss:.6f}",
              flush=True)
    (kept, kept_mesh), (flushed, flushed_mesh) = runs[False], runs[True]
    same = torch.equal(kept.latent, flushed.latent)
    print(f"subnormals flushed vs kept: fit {kept.time_s / flushed.time_s:.2f}x, mesh "
          f"{kept_mesh.time_s / flushed_mesh.time_s:.2f}x faster; same latent code: {same}")


def bench_restarts(decoder, latents, cpu, pts, sdf, warm_latent, codes: int = 3) -> None:
    """A cold restart (warm + cold + ``codes`` training codes): separate fits vs one batch."""
    mean = latents.mean(0)
    starts = [Start(warm_latent, warm=True), Start(mean, warm=False)]
    starts += [Start(c, warm=True) for c in best_codes(decoder, latents, pts, sdf, codes, cpu)]
    separate = [fit_latent(decoder, pts, sdf, cpu, mean_latent=mean,
                           init_latent=s.latent if s.warm else None) for s in starts]
    t_separate = sum(r.time_s for r in separate)
    batched = fit_latents(decoder, pts, sdf, starts, cpu)
    t_batched = batched[0].time_s
    best_s, best_b = min(r.loss for r in separate), min(r.loss for r in batched)
    print(f"{f'cold restart, {len(starts)} starts separate':>34}: {t_separate:6.2f} s, best loss "
          f"{best_s:.5f}")
    print(f"{f'cold restart, {len(starts)} starts batched':>34}: {t_batched:6.2f} s, best loss "
          f"{best_b:.5f}")
    print(f"batched vs separate starts: {t_separate / t_batched:.2f}x faster; "
          f"{t_batched / separate[0].time_s:.2f}x the warm update alone")


def bench_placement(args, obj, touches) -> None:
    """Known vs estimated placement through Reconstructor, the same touches in the world."""
    from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
    from touchsdf_sim.placement_prior import PlacementError, told_placement
    from touchsdf_sim.scene import SceneConfig, placement_pose

    scale = 0.2
    pose = placement_pose(obj.vertices, replace(SceneConfig(), object_scale=scale))
    error = PlacementError.parse(args.placement_error)
    base = ReconConfig.from_yaml()
    base = replace(base, num_threads=args.threads, model_dir=args.model,
                   patches=replace(base.patches, offsets=()))  # the touches carry their offsets
    runs = [("known", "known", base), ("estimate", "estimate", base)]
    if args.compare_config:
        other = ReconConfig.from_yaml(args.compare_config)
        other = replace(other, num_threads=args.threads, model_dir=args.model,
                        patches=replace(other.patches, offsets=()))
        stem = Path(args.compare_config).stem
        runs += [(f"known {stem}", "known", other), (f"estimate {stem}", "estimate", other)]
    sensor_poses = sensor_poses_world(touches, obj.vertices, obj.faces, pose, scale)
    print(f"placement: {sum(p is not None for p in sensor_poses)} of {len(touches)} touches carry "
          "a sensor pose (free space; the others' sensor would reach into the object)")
    times = {}
    for name, mode, config in runs:
        recon = Reconstructor(replace(config, placement=replace(config.placement, mode=mode)))
        told = (pose, scale) if mode == "known" else told_placement(pose, scale, error,
                                                                    args.seed, obj.object_id)
        recon.set_object(*told)
        for i, (p, d, *_) in enumerate(touches):
            world = scale * p.astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
            recon.add_patch(i, world, np.zeros_like(world), scale * d.astype(np.float64),
                            sensor_pose_world=sensor_poses[i])
            if i + 1 == args.touches:
                full = recon.fit(warm_start=False)
        more = recon.fit()
        mesh = recon.mesh(resolution=128)
        true_frame = normalised_vertices(recon.to_world(mesh.vertices), pose, scale)
        m = mesh_metrics(true_frame, mesh.faces, obj.vertices, obj.faces)
        times[name] = full.result.time_s
        told_label = "true placement" if mode == "known" else f"told {error.label()}"
        print(f"{f'placement {name} ({told_label})':>34}: {full.result.time_s:6.2f} s full fit, "
              f"{more.result.time_s:5.2f} s +1 touch; true frame CD30k "
              f"{m['chamfer_distance_30k']:.5f}, F@1% {m['fscore_1pct']:.3f}", flush=True)
    for name in times:
        if name.startswith("estimate"):
            known = "known" + name.removeprefix("estimate")
            print(f"goal: {name} full fit {times[name]:.2f} s vs {known} {times[known]:.2f} s = "
                  f"{times[name] / times[known]:.1f}x (<= 2x)")


def bench_decision(args, touches, repeats: int = 5) -> None:
    """Where to touch next (active touch), timed beside the warm fit it follows."""
    import time

    from touchsdf_objects.objects import load_object
    from touchsdf_recon.active_touch import OBJECTIVE_UNITS
    from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
    from touchsdf_sim.scene import SceneConfig, placement_pose
    from touchsdf_sim.touch import TouchConfig

    obj = load_object(args.object)
    scale = 0.2
    pose = placement_pose(obj.vertices, replace(SceneConfig(), object_scale=scale))
    base = ReconConfig.from_yaml()
    recon = Reconstructor(replace(base, num_threads=args.threads, model_dir=args.model,
                                  patches=replace(base.patches, offsets=())))
    recon.set_object(pose, scale)
    sensor_poses = sensor_poses_world(touches, obj.vertices, obj.faces, pose, scale)
    for i, (p, d, *_) in enumerate(touches[: args.touches + 1]):
        world = scale * p.astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
        recon.add_patch(i, world, np.zeros_like(world), scale * d.astype(np.float64),
                        sensor_pose_world=sensor_poses[i])
        if i + 1 == args.touches:
            recon.fit(warm_start=False)
    warm = recon.fit()
    # as many suggestions as sim_node considers per touch (touch.yaml guided_max_candidates)
    count = TouchConfig.from_yaml().guided_max_candidates
    shipped = recon.config.active_touch
    # the shipped pool for every objective, and the small pool shipped before session 31 (the
    # decoder's whole box, 16 suggestions: ablations/recon_active_small_pool.yaml) beside it
    cases = [(objective, objective, shipped, count) for objective in OBJECTIVE_UNITS]
    cases.append(("information, small pool", "information",
                  replace(shipped, proposal_half_width=1.0), 16))
    for name, objective, active_touch, wanted in cases:
        recon.config = replace(recon.config, active_touch=replace(active_touch,
                                                                  objective=objective))
        recon.suggest_touches(wanted)  # warm-up (the prior precision is computed once per model)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            suggestion = recon.suggest_touches(wanted)
            times.append(time.perf_counter() - t0)
        decision = float(np.median(times))
        pool = " -> ".join(f"{v}" for v in suggestion.pool.values())
        print(f"{f'next touch (active, {name})':>41}: {decision:6.2f} s decision (median of "
              f"{repeats}: {', '.join(f'{t:.2f}' for t in times)}), {len(suggestion.points)} "
              f"candidates of {wanted} asked (pool {pool}), best {suggestion.scores[0]:.3g} "
              f"{OBJECTIVE_UNITS[objective]}; the +1 touch fit before it "
              f"{warm.result.time_s:.2f} s", flush=True)
        print(f"goal: decision ({name}) {decision:.2f} s (<= 1 s) = "
              f"{decision / warm.result.time_s:.2f}x the +1 touch fit")
    recon.config = replace(recon.config, active_touch=shipped)


if __name__ == "__main__":
    sys.exit(main())
