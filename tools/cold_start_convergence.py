#!/usr/bin/env python3
"""Does a cold start converge before the early stop ends it? One object's touches, refitted.

Runs one reconstruction (`reconstruct_object.run`, the shipped fit after every touch), then on
its final samples fits the mean code again with no early stop for several iteration budgets, and
the prior-ceiling code (the latent fitted to the true shape's dense SDF samples,
tools/prior_ceiling.py) refitted on the same touches. Prints each fit's loss beside its F@1% and
CD30k: whether a lower touch loss means a better shape (docs/results.md, "Cold starts that stop
too early").

    python tools/cold_start_convergence.py objsim:waterbottle --touches 10 --strategy active

Exits non-zero with a one-line reason on a bad object spec.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("object", help="object spec, e.g. objsim:waterbottle or mug:1000")
    parser.add_argument("--touches", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--strategy", choices=("random", "active"), default="active")
    parser.add_argument("--budgets", type=int, nargs="+", default=[100, 200, 300, 600, 1000],
                        help="iterations of the mean-code refits (no early stop)")
    args = parser.parse_args(argv)
    if args.touches < 1 or any(b < 1 for b in args.budgets):
        parser.error("--touches and --budgets must be >= 1")

    from prior_ceiling import dense_fit
    from touchsdf_objects.objects import load_object
    from touchsdf_recon.latent_fit import Start, fit_latents
    from touchsdf_recon.meshing import mesh_decoder
    from touchsdf_recon.metrics import mesh_metrics

    from touchsdf_bringup import reconstruct_object

    try:
        truth = load_object(args.object)
    except (ValueError, FileNotFoundError, KeyError) as err:
        print(f"cold_start_convergence: {err}", file=sys.stderr)
        return 2
    made: list = []  # the run's Reconstructor, as it stands after the last fit
    reconstruct_object.run(args.object, args.touches, args.seed, strategy=args.strategy,
                           fit_every_touch=True, checkpoints=(args.touches,),
                           final_resolution=128, progress=False,
                           on_checkpoint=lambda recon, _entry: made.append(recon))
    recon = made[-1]
    points, sdf, bound = recon.all_samples()

    def shape(latent) -> str:
        mesh = mesh_decoder(recon.decoder, latent, recon.config.final_meshing)
        m = mesh_metrics(mesh.vertices, mesh.faces, truth.vertices, truth.faces, args.seed)
        return f"F@1% {m['fscore_1pct']:.3f}  CD30k {m['chamfer_distance_30k']:.5f}"

    def refit(start: Start, config) -> tuple[float, int, str]:
        fit = fit_latents(recon.decoder, points, sdf, [start], config, lower_bound=bound)[0]
        return fit.loss, fit.iterations, shape(fit.latent)

    print(f"{args.object}, {args.touches} {args.strategy} touches, seed {args.seed}")
    print(f"  shipped fit chain: loss {recon.last_fit.result.loss:.6f}  {shape(recon.latent)}")
    loss, its, text = refit(Start(recon.mean_latent.clone(), warm=False), recon.fit_config)
    print(f"  mean code, shipped recipe: loss {loss:.6f} after {its} iterations  {text}")
    for budget in args.budgets:
        config = dataclasses.replace(recon.fit_config, tol=0.0, max_iterations=budget)
        loss, its, text = refit(Start(recon.mean_latent.clone(), warm=False), config)
        print(f"  mean code, {budget} iterations, no early stop: loss {loss:.6f}  {text}")
    ceiling, _ = dense_fit(recon, truth.vertices, truth.faces, args.object, 16384, args.seed)
    loss, its, text = refit(Start(ceiling.latent.clone(), warm=True), recon.fit_config)
    print(f"  prior-ceiling code ({shape(ceiling.latent)} on dense samples), refitted on the "
          f"touches: loss {loss:.6f}  {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
