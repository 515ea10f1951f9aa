#!/usr/bin/env python3
"""What the shape prior can express at all: the latent fit to the true shape's dense SDF samples.

Touches see part of an object; this fit sees all of it (the samples a training object gets:
uniform, near-surface and tight-box, `sdf_data.SamplingConfig`), with the shipped fit's recipe
and starts (the mean code and the training codes that best explain the samples). Its score is
the prior's ceiling for the object: no touch strategy or placement search can do better with a
frozen decoder, so it splits a reconstruction's error into what the prior cannot express and
what the touches did not show (docs/results.md, "Real objects"). Also scored: the decoder at
the best training code without any fit (the nearest shape the prior knows).

    python tools/prior_ceiling.py --real test --output runs/prior_ceiling/real_test
    python tools/prior_ceiling.py --objects mug:1000 bowl:1001 --output runs/prior_ceiling/x
    python tools/prior_ceiling.py --real test --deepsdf-dir runs/deepsdf_cpu_real ...

Writes OUTPUT/results.csv (a row per object; `nearest_*`: the nearest training code) and
prints a table with the means.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

METRICS = ("chamfer_distance_30k", "fscore_1pct", "fscore_2pct", "chamfer_distance",
           "chamfer_distance_10k")
FIELDS = ("object", "category", *METRICS, "chamfer_floor_30k", "loss", "iterations", "time_s",
          *(f"nearest_{m}" for m in METRICS))


def dense_fit(recon, vertices: np.ndarray, faces: np.ndarray, spec: str, num_points: int,
              seed: int):
    """The shipped fit's starts (the mean code and the best training codes) fitted to
    ``num_points`` dense SDF samples of the true mesh (normalised frame): (best FitResult,
    nearest training code)."""
    from touchsdf_recon.latent_fit import Start, best_codes, fit_latents
    from touchsdf_recon.sdf_data import SamplingConfig, object_seed, sample_sdf

    samples = sample_sdf(vertices, faces, SamplingConfig(), object_seed(seed, spec))
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(samples.xyz), min(num_points, len(samples.xyz)), replace=False)
    points, sdf = samples.xyz[pick], samples.sdf[pick]
    codes = best_codes(recon.decoder, recon.training_latents, points, sdf,
                       max(1, recon.config.training_code_starts), recon.fit_config, seed=seed)
    starts = [Start(recon.mean_latent.clone(), warm=False)] + [Start(c, warm=False) for c in codes]
    results = fit_latents(recon.decoder, points, sdf, starts, recon.fit_config)
    return min(results, key=lambda r: r.loss), codes[0]


def ceiling_row(spec: str, model_dir: str | None, num_points: int, seed: int) -> dict:
    """One object's row: the fit to dense samples, and (``nearest_*``) the nearest training code."""
    import torch
    from touchsdf_objects.objects import load_object
    from touchsdf_recon.meshing import mesh_decoder
    from touchsdf_recon.metrics import mesh_metrics
    from touchsdf_recon.reconstructor import ReconConfig, Reconstructor

    config = ReconConfig.from_yaml()
    if model_dir:
        config = dataclasses.replace(config, model_dir=model_dir)
    recon = Reconstructor(config)  # the shipped fit recipe, decoder and training codes
    truth = load_object(spec)

    # every piece of the mesh: the ceiling measures what the decoder expresses, and the final
    # meshing's largest piece drops real parts of these dense fits that marching cubes cut off
    # more than attached_gap away (objsim:wineglass's foot, ycb:025_mug's handle, the YCB
    # bowl's thin wall: results.md, "The final mesh's largest piece on dense fits")
    meshing = dataclasses.replace(config.final_meshing, keep_largest_component=False)

    def score(latent: torch.Tensor) -> dict:
        mesh = mesh_decoder(recon.decoder, latent, meshing)
        return mesh_metrics(mesh.vertices, mesh.faces, truth.vertices, truth.faces, seed)

    t0 = time.perf_counter()
    best, nearest = dense_fit(recon, truth.vertices, truth.faces, spec, num_points, seed)
    elapsed = time.perf_counter() - t0
    near = score(nearest)
    return {"object": spec, "category": truth.category, **score(best.latent), "loss": best.loss,
            "iterations": best.iterations, "time_s": round(elapsed, 2),
            **{f"nearest_{m}": near[m] for m in METRICS}}


def object_specs(args: argparse.Namespace) -> list[str]:
    from touchsdf_objects.mesh_sources import real_objects

    specs = list(args.objects)
    if args.real:
        specs += [o.spec for o in real_objects(split=args.real)]
    if not specs:
        raise ValueError("name objects with --objects and/or --real train|test")
    return specs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", nargs="*", default=[], help="object specs (mug:1000 ...)")
    parser.add_argument("--real", choices=("train", "test"), default=None,
                        help="add the real objects of this split")
    parser.add_argument("--deepsdf-dir", default=None, help="DeepSDF model (default: shipped)")
    parser.add_argument("--points", type=int, default=16384,
                        help="dense SDF samples the fit sees (of 35000 drawn)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        specs = object_specs(args)
    except ValueError as err:
        print(f"prior_ceiling: {err}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    args.output.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for spec in tqdm(specs, desc="objects", unit="object"):
        try:
            rows.append(ceiling_row(spec, args.deepsdf_dir, args.points, args.seed))
        except (ValueError, FileNotFoundError) as err:  # a bad spec, mesh or model folder
            print(f"prior_ceiling: {err}", file=sys.stderr)
            return 1
        with open(args.output / "results.csv", "w", newline="") as f:  # after every object
            writer = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)
    print(f"{'object':<26} {'dense: CD30k':>12} {'F@1%':>6}   {'nearest code: CD30k':>19} "
          f"{'F@1%':>6}")
    for r in rows + [{"object": "mean", **{k: float(np.mean([r[k] for r in rows]))
                                          for k in FIELDS if k.startswith(("chamfer", "fscore",
                                                                           "nearest"))}}]:
        print(f"{r['object']:<26} {r['chamfer_distance_30k']:>12.5f} {r['fscore_1pct']:>6.3f}   "
              f"{r['nearest_chamfer_distance_30k']:>19.5f} {r['nearest_fscore_1pct']:>6.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
