"""evaluate: the paper's tables over many objects - reconstruct_object's pipeline in a loop.

    evaluate --categories bowl mug --instances 1000-1004 --touches 1 5 10 20 40 --seeds 0
             --output runs/eval_unseen [--workers 2] [--mode cnn] [--baselines]
             [--rotations none x:5 x:10] [--deepsdf-dir 'runs/deepsdf_cpu_{category}']
             [--gallery docs/figures/gallery_unseen.png]

One run per (object, seed) touches the object up to the largest touch count and scores the
warm-started reconstruction at every requested count (as the live graph would). Each run is
written to OUTPUT/runs/ as soon as it ends, so an interrupted evaluation resumes where it stopped.
Writes OUTPUT/results.csv (a row per object, seed and touch count), OUTPUT/summary.md (mean and std
per category) and OUTPUT/cd_vs_touches.png. Objects with instance < 500 are marked seen (training
objects), >= 1000 unseen.

``--rotations`` repeats every run with the object turned about its normalised x, y or z axis while
the reconstruction assumes the canonical pose (appendix Table 3); summary.md then has a table per
rotation and the degradation relative to the canonical pose ("none"). ``--deepsdf-dir`` picks the
DeepSDF model, with ``{category}`` for one model per category (appendix Table 5). ``--gallery PNG``
keeps each run's mesh and patches (OUTPUT/runs/*.gallery.npz) and draws one object per category
(paper Figs. 5-6).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import sys
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from touchsdf_common.cli import interruptible, pool_worker_signals
from touchsdf_common.files import atomic_write, atomic_write_text
from touchsdf_sim.object_args import object_spec, parse_size
from touchsdf_sim.placement_prior import PlacementError

from touchsdf_bringup.evaluate_report import (  # noqa: F401 - re-exported: evaluate's report
    BASELINES,
    METRICS,
    TOUCH_COUNTS,
    baseline_table,
    curve_figure,
    floor_line,
    gallery,
    gallery_path,
    load_gallery_entry,
    pose_table,
    rotation_label,
    rows_of,
    split_of,
    summarise,
)
from touchsdf_bringup.reconstruct_object import (
    add_session_options,
    image_noise_m,
    touch_config,
)


def parse_instances(text: str) -> list[int]:
    """'1000-1004' or '3' or '1,5,9' -> instance numbers."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        if not lo.isdigit() or (sep and not hi.isdigit()):
            raise ValueError(f"bad instance range {text!r} (use e.g. 1000-1004 or 3,7)")
        out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    return out


def run_key(spec: str, seed: int, rotation: tuple[str, float] | None = None) -> str:
    """File name of one run (the canonical pose keeps the key it had before rotations existed)."""
    key = f"{spec.replace(':', '_').replace('/', '_')}__seed{seed}"
    return key if rotation is None else f"{key}__rot{rotation[0]}{rotation[1]:g}"


def save_gallery_data(path: Path, result) -> None:
    """One run's ground truth, patches and final mesh (normalised frame) for the gallery."""
    patches = result.patches_normalised
    atomic_write(path, lambda fh: np.savez_compressed(
        fh, truth_vertices=result.truth_normalised[0], truth_faces=result.truth_normalised[1],
        mesh_vertices=result.mesh_normalised[0], mesh_faces=result.mesh_normalised[1],
        patch_points=np.concatenate(patches) if patches else np.zeros((0, 3)),
        patch_sizes=np.array([len(p) for p in patches], dtype=np.int64)))


def _one_run(job: dict) -> dict:
    """Worker: one object and seed (a separate process; torch with one thread)."""
    import torch

    torch.set_num_threads(job["threads"])
    from touchsdf_recon.reconstructor import ReconConfig
    from touchsdf_sim.touch import TouchConfig

    from touchsdf_bringup.reconstruct_object import _jsonable, run

    config = ReconConfig.from_yaml(job["recon_config"])
    import dataclasses

    config = dataclasses.replace(config, num_threads=job["threads"])
    if job["deepsdf_dir"]:
        config = dataclasses.replace(config, model_dir=job["deepsdf_dir"])
    rotation = tuple(job["rotation"]) if job["rotation"] else None
    result = run(job["object"], max(job["touches"]), job["seed"], mode=job["mode"],
                 accessible_only=job["accessible_only"],
                 arm="xarm6" if job["accessible_only"] else "none",
                 checkpoints=job["touches"], recon_config=config, progress=False,
                 baselines=job["baselines"], object_rotation=rotation, scale=job.get("size"),
                 placement=job.get("placement"), estimate_tilt=job.get("estimate_tilt"),
                 placement_error=PlacementError.parse(job.get("placement_error", "none")),
                 strategy=job.get("strategy", "random"),
                 fit_every_touch=job.get("fit_every_touch", False),
                 image_noise_m=job.get("image_noise_m", 0.0),
                 model_dir=job.get("cnn_dir") or None,
                 segment_contact=job.get("segment_contact", True),
                 touch_config=TouchConfig.from_yaml(job["touch_config"])
                 if job.get("touch_config") else None)
    out = _jsonable({**result.metrics, "setup": job["setup"]})
    path = Path(job["out"])
    if job["gallery"]:
        save_gallery_data(gallery_path(path), result)
    atomic_write_text(path, json.dumps(out) + "\n")
    return out


@contextlib.contextmanager
def _terminate_on_interrupt(pool: ProcessPoolExecutor):
    """On Ctrl-C/SIGTERM: cancel queued runs and end the running ones now, instead of the pool's
    exit waiting for them; finished runs are already on disk (atomic), so a rerun resumes."""
    try:
        yield
    except KeyboardInterrupt:
        running = list((getattr(pool, "_processes", None) or {}).values())  # no public terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        for process in running:
            process.terminate()
        raise


@interruptible("evaluate", "finished runs are kept in OUTPUT/runs: rerun the command to resume")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--categories", nargs="+",
                        default=["bowl", "bottle", "camera", "jar", "guitar", "mug"])
    parser.add_argument("--instances", default="1000-1002",
                        help="e.g. 1000-1004 (unseen), or none for no procedural objects")
    parser.add_argument("--objects", nargs="*", default=[],
                        help="extra object specs or mesh files (added to categories x instances)")
    parser.add_argument("--real", choices=("train", "test"), default=None,
                        help="add the catalogued real meshes of that split "
                        "(config/real_objects.yaml; of --categories only)")
    parser.add_argument("--touches", nargs="+", type=int, default=list(TOUCH_COUNTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--mode", choices=("cnn", "analytic", "flat_disc"), default="cnn")
    parser.add_argument("--whole-surface", action="store_true")
    parser.add_argument("--baselines", action="store_true", help="also score the baselines")
    parser.add_argument("--recon-config", default=None)
    parser.add_argument("--rotations", nargs="+", default=["none"], metavar="AXIS:DEG",
                        help="object poses: none (canonical) and/or x:5, y:10, ... (rotation "
                        "about the normalised frame's axis, unknown to the reconstruction)")
    parser.add_argument("--deepsdf-dir", default="",
                        help="DeepSDF model folder (default: recon config's, the shipped model); "
                        "{category} becomes each object's category, e.g. runs/deepsdf_cpu_{category}")
    parser.add_argument("--cnn-dir", default="",
                        help="touch CNN folder (touch_cnn.pt + card.json; default: the shipped "
                        "one), for --mode cnn")
    parser.add_argument("--gallery", type=Path, default=None, metavar="PNG",
                        help="also keep meshes and patches and draw one object per category")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, required=True)
    add_session_options(parser)
    args = parser.parse_args(argv)
    try:
        from touchsdf_bringup.reconstruct_object import parse_rotation

        placement_error = PlacementError.parse(args.placement_error).label()
        noise_m = image_noise_m(args)
        touch_config(args)  # a bad --touch-config fails here, not in every worker

        instances = [] if args.instances == "none" else parse_instances(args.instances)
        specs = [f"{c}:{i}" for c in args.categories for i in instances]
        if args.real:
            from touchsdf_objects.mesh_sources import real_objects

            specs += [o.spec for o in real_objects(args.real) if o.category in args.categories]
        specs += [object_spec(s, args) for s in args.objects]
        size = parse_size(args.size)
        rotations = list(dict.fromkeys(parse_rotation(r) for r in args.rotations))
        if not specs or min(args.touches) < 1 or args.workers < 1:
            raise ValueError("need objects, touch counts >= 1 and workers >= 1")
    except ValueError as err:
        print(f"evaluate: error: {err}", file=sys.stderr)
        return 2
    runs_dir = args.output / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    # what a stored run must have been made with to be reused (runs without it predate the check)
    setup = {"mode": args.mode, "accessible_only": not args.whole_surface,
             "deepsdf_dir": args.deepsdf_dir, "recon_config": args.recon_config}
    if size is not None:  # runs without it were made at the default size
        setup["size"] = size
    if args.placement is not None or placement_error != PlacementError().label():
        setup.update(placement=args.placement, placement_error=placement_error,
                     estimate_tilt=args.estimate_tilt)
    if args.strategy != "random" or args.fit_every_touch:  # runs without it: random, checkpoints
        setup.update(strategy=args.strategy, fit_every_touch=args.fit_every_touch)
    if args.touch_config:  # runs without it: the shipped touch.yaml
        setup["touch_config"] = args.touch_config
    if args.cnn_dir:  # runs without it: the shipped CNN
        setup["cnn_dir"] = args.cnn_dir
    if noise_m or not args.segment_contact:  # runs without it: clean maps, segmented
        setup.update(image_noise_m=noise_m, segment_contact=args.segment_contact)
    jobs, done, gallery_runs = [], [], []
    for spec in specs:
        for seed in args.seeds:
            for rotation in rotations:
                out = runs_dir / f"{run_key(spec, seed, rotation)}.json"
                if out.is_file() and (args.gallery is None or gallery_path(out).is_file()):
                    stored = json.loads(out.read_text())
                    if stored.get("setup", setup) != setup:
                        print(f"evaluate: error: {out} was made with {stored['setup']}, not "
                              f"{setup}; use another --output", file=sys.stderr)
                        return 2
                    done.append(stored)
                    gallery_runs.append((stored, gallery_path(out)))
                    continue
                jobs.append({"object": spec, "seed": seed, "touches": sorted(args.touches),
                             "mode": args.mode, "accessible_only": not args.whole_surface,
                             "baselines": args.baselines, "recon_config": args.recon_config,
                             "rotation": rotation, "deepsdf_dir": args.deepsdf_dir,
                             "cnn_dir": args.cnn_dir,
                             "gallery": args.gallery is not None, "setup": setup,
                             "threads": 1 if args.workers > 1 else 2, "out": str(out),
                             "size": size, "placement": args.placement,
                             "placement_error": placement_error,
                             "estimate_tilt": args.estimate_tilt,
                             "strategy": args.strategy,
                             "fit_every_touch": args.fit_every_touch,
                             "image_noise_m": noise_m,
                             "segment_contact": args.segment_contact,
                             "touch_config": args.touch_config})
    from tqdm import tqdm

    started, failures = time.perf_counter(), []
    with tqdm(total=len(jobs) + len(done), initial=len(done), desc="evaluate",
              unit="run") as bar:
        with ProcessPoolExecutor(max_workers=args.workers, initializer=pool_worker_signals) as pool, \
                _terminate_on_interrupt(pool):
            futures = {pool.submit(_one_run, job): job for job in jobs}
            for future in as_completed(futures):
                job = futures[future]
                try:
                    done.append(future.result())
                    gallery_runs.append((done[-1], gallery_path(Path(job["out"]))))
                except Exception as err:  # noqa: BLE001 - one object failing is reported
                    rot = f" rotation {job['rotation']}" if job["rotation"] else ""
                    failures.append(f"{job['object']} seed {job['seed']}{rot}: {err}")
                bar.update(1)
    rows = [row for run in done for row in rows_of(run)]
    if not rows:
        print("evaluate: error: no run succeeded: " + "; ".join(failures), file=sys.stderr)
        return 1
    with open(args.output / "results.csv", "w", newline="") as fh:
        first = ("object", "category", "split", "seed", "mode", "rotation_axis", "rotation_deg",
                 "touches")
        keys = sorted({k for r in rows for k in r},
                      key=lambda k: (k not in first, first.index(k) if k in first else 0, k))
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    model = f", DeepSDF {args.deepsdf_dir}" if args.deepsdf_dir else ""
    summary = [f"# Evaluation ({len(done)} runs, mode {args.mode}, "
               f"{'whole surface' if args.whole_surface else 'accessible'} touches{model})"]
    by_rotation: dict = defaultdict(list)
    for r in rows:
        by_rotation[(r["rotation_axis"], r["rotation_deg"])].append(r)
    for rot, group in sorted(by_rotation.items(), key=lambda kv: (kv[0][0] != "none", kv[0])):
        pose = f" ({rotation_label(*rot)} pose)" if len(by_rotation) > 1 else ""
        summary += ["", f"Chamfer distance (30000 samples, normalised frame), mean ± std{pose}:",
                    "", summarise(group), "",
                    f"F-score at 1 % of the diagonal (30000 samples){pose}:", "",
                    summarise(group, "fscore_1pct"), "",
                    f"Chamfer distance with 10000 samples{pose}:", "",
                    summarise(group, "chamfer_distance_10k"), "",
                    f"Chamfer distance with 2048 samples (TouchSDF's tables){pose}:", "",
                    summarise(group, "chamfer_distance"), "", floor_line(group)]
        if any(r.get("placement") == "estimate"
               or not PlacementError.parse(r.get("placement_error") or "none").is_zero
               for r in group):
            summary += ["", f"Placement error after the fit{pose} (told: "
                        f"{group[0].get('placement_error')}, placement "
                        f"{group[0].get('placement')}), mean (size: signed):", "",
                        "Centre (mm):", "", summarise(group, "placement_position_error_mm"), "",
                        "Size (%):", "", summarise(group, "placement_scale_error_pct"), "",
                        "Yaw (deg):", "", summarise(group, "placement_yaw_error_deg")]
    ref_touches = 20 if 20 in args.touches else max(args.touches)
    canonical_rows = by_rotation.get(("none", 0.0)) or rows
    table = baseline_table(canonical_rows, ref_touches)
    if table:
        summary += ["", "Baselines on the same touches:", "", table]
    table = pose_table(rows, ref_touches, "chamfer_distance_30k")
    if table:
        summary += ["", "Pose sensitivity (object turned, reconstruction assumes the canonical "
                    "pose):", "", table]
    if failures:
        summary += ["", "Failed runs:", *[f"- {f}" for f in failures]]
    (args.output / "summary.md").write_text("\n".join(summary) + "\n")
    curve_figure(canonical_rows, args.output / "cd_vs_touches.png")
    if args.gallery is not None:
        gallery(gallery_runs, args.gallery, args.categories)
    print("\n".join(summary))
    extra = f", {args.gallery}" if args.gallery is not None else ""
    print(f"\nevaluate: {len(jobs)} new run(s) in {time.perf_counter() - started:.0f} s -> "
          f"{args.output}/results.csv, summary.md, cd_vs_touches.png{extra}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
