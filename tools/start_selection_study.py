#!/usr/bin/env python3
"""Which of a cold start's fits is the best shape, and which one each selector keeps.

Runs reconstructions with hold-out start selection (ablations/recon_start_holdout.yaml, known
placement), and at each checkpoint's cold start meshes every candidate fit (the warm chain,
the mean code, the training codes) and scores it against the truth. Per object and touch
count it prints each candidate's fit loss, held-out loss and F@1% / CD30k, and in the end the
mean score of the candidate each rule keeps: the lowest fit loss, the lowest held-out loss,
and the best shape (the oracle: what no selector among these candidates can beat).

    python tools/start_selection_study.py --real test --output runs/holdout/study_real
    python tools/start_selection_study.py --objects objsim:waterbottle mug:1000 --output ...

Writes OUTPUT/candidates.csv (a row per candidate). Exits non-zero with a one-line reason on
a bad object spec.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HOLDOUT = ROOT / "src/touchsdf_recon/config/ablations/recon_start_holdout.yaml"
FIELDS = ("object", "category", "touches", "candidate", "loss", "holdout", "chosen",
          "by_loss", "fscore_1pct", "chamfer_distance_30k")


def study(spec: str, touches: list[int], seed: int, recon_config: str) -> list[dict]:
    """One object's reconstruction; a row per candidate of each hold-out choice."""
    from touchsdf_recon.meshing import mesh_decoder
    from touchsdf_recon.metrics import mesh_metrics
    from touchsdf_recon.reconstructor import ReconConfig

    from touchsdf_bringup import reconstruct_object

    config = ReconConfig.from_yaml(recon_config)
    if config.placement.mode != "known":
        raise ValueError("the study scores candidates in the told frame: placement known only")
    rows: list[dict] = []

    def on_checkpoint(recon, entry: dict) -> None:
        choice = recon.last_selection
        if choice is None:
            return
        truth = entry["truth"]
        for i, latent in enumerate(choice.latents):
            mesh = mesh_decoder(recon.decoder, latent, recon.config.live_meshing)
            m = mesh_metrics(mesh.vertices, mesh.faces, truth.vertices, truth.faces, seed)
            rows.append({"object": spec, "category": truth.category,
                         "touches": entry["touches"], "candidate": i,
                         "loss": choice.losses[i], "holdout": choice.holdout[i],
                         "chosen": int(i == choice.chosen), "by_loss": int(i == choice.by_loss),
                         "fscore_1pct": m["fscore_1pct"],
                         "chamfer_distance_30k": m["chamfer_distance_30k"]})

    reconstruct_object.run(spec, max(touches), seed, checkpoints=tuple(touches),
                           recon_config=config, progress=False, on_checkpoint=on_checkpoint)
    return rows


def summary(rows: list[dict]) -> str:
    """Mean F@1% / CD30k of the candidate each rule keeps, per touch count."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["object"], r["touches"]), []).append(r)
    by_count: dict[int, dict[str, list[tuple[float, float]]]] = {}
    for (_, count), cands in groups.items():
        rules = {"fit loss": min(cands, key=lambda r: r["loss"]),
                 "hold-out": min(cands, key=lambda r: r["holdout"]),
                 "best shape (oracle)": max(cands, key=lambda r: r["fscore_1pct"])}
        for rule, r in rules.items():
            by_count.setdefault(count, {}).setdefault(rule, []).append(
                (r["fscore_1pct"], r["chamfer_distance_30k"]))
    lines = ["| touches | objects | rule | mean F@1% | mean CD30k |", "|---|---|---|---|---|"]
    for count in sorted(by_count):
        for rule, scores in by_count[count].items():
            f, cd = np.mean(scores, axis=0)
            lines.append(f"| {count} | {len(scores)} | {rule} | {f:.3f} | {cd:.5f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="*", default=[])
    parser.add_argument("--real", choices=("train", "test"), default=None)
    parser.add_argument("--touches", type=int, nargs="+", default=[1, 5, 10, 20, 40],
                        help="checkpoints (evaluate's default: the same chain of fits)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--recon-config", default=str(HOLDOUT))
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args(argv)
    from touchsdf_objects.mesh_sources import real_objects

    specs = list(args.objects) + ([o.spec for o in real_objects(args.real)] if args.real else [])
    if not specs:
        parser.error("give --objects or --real")
    rows: list[dict] = []
    for spec in specs:
        try:
            rows += study(spec, args.touches, args.seed, args.recon_config)
        except (ValueError, FileNotFoundError, KeyError) as err:
            print(f"start_selection_study: {spec}: {err}", file=sys.stderr)
            return 2
        print(f"{spec}: done ({len(rows)} candidate rows)", flush=True)
    args.output.mkdir(parents=True, exist_ok=True)
    with open(args.output / "candidates.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
