#!/usr/bin/env python3
"""Markdown table of docs/results.md's "Placement from touch" section, from docs/results/.

    python tools/placement_table.py        # prints the table (paste into results.md)

Reads placement_<condition>.csv (evaluate --placement ... --placement-error ..., 20 touches,
12 unseen procedural + 10 real test objects; commands in tools/regenerate_results.sh; the
`_mean_code` run is the estimate before matched codes and offsets, `_no_polish` the one
without the survivors' polish, `_before_free_space` the configuration shipped before session 22 (no
sensor free space, the search ranked by its loss alone, every mesh piece), kept for comparison:
`--recon-config src/touchsdf_recon/config/ablations/recon_placement_<mean_code|no_polish>.yaml`
or `ablations/recon_before_free_space.yaml`)
and gives, per condition and split, the means over objects of CD30k, F@1%, the CD30k ratio to
the known placement of the same configuration (the rows before session 22 to its known row),
and the placement error after the fit: centre offset (mm), |size error| (%), and the yaw error
(deg) of the objects whose yaw is visible (mugs, cameras; a bowl looks the same turned).
Objects a run failed on are counted in neither row of a pair.

Then the pose-sensitivity table with the placement estimated (pose_sensitivity_estimate.csv,
evaluate --placement estimate --estimate-tilt --rotations none x:10 y:10 z:10) beside the same
objects' known-placement rows of pose_sensitivity_unseen.csv; "tilt fitted" is the mean
placement_tilt_error_deg, the tilt the fit applied against the turned object's own frame.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"
CONDITIONS = {  # CSV stem -> label (the first is the reference of the ratio)
    "placement_known": "known (the truth)",
    "placement_known_before_free_space": "known, before session 22 (no free space)",
    "placement_known_2cm20any": "known, told 2 cm / 20 % / any yaw off",
    "placement_estimate_1cm10": "estimate, told 1 cm / 10 % / 0 deg off",
    "placement_estimate_2cm20any_mean_code": "estimate from the mean code (no free space, "
                                             "before), told 2 cm / 20 % / any yaw off",
    "placement_estimate_2cm20any_no_polish": "estimate without the polish (no free space, "
                                             "before), told 2 cm / 20 % / any yaw off",
    "placement_estimate_2cm20any_before_free_space": "estimate before session 22 (no free space, "
                                                     "ranked by loss), told 2 cm / 20 % / any yaw off",
    "placement_estimate_2cm20any": "estimate, told 2 cm / 20 % / any yaw off",
    "placement_estimate_2cm20any_tilt10_before_free_space": "estimate (+ tilt) before session 22, "
                                                            "told 2 cm / 20 % / any yaw / 10 deg",
    "placement_estimate_2cm20any_tilt10": "estimate (+ tilt), told 2 cm / 20 % / any yaw / 10 deg",
}
# the known fit each condition's ratio is taken against: the configuration it ran with
BEFORE = "placement_known_before_free_space"
REFERENCE = {stem: BEFORE for stem in CONDITIONS
             if "before" in stem or stem.endswith(("_mean_code", "_no_polish"))}
SPLITS = {"unseen": "unseen procedural", "real-test": "real test"}
YAW_VISIBLE = ("mug", "camera")


POSES = {("none", 0.0): "canonical", ("x", 10.0): "x 10 deg", ("y", 10.0): "y 10 deg (yaw)",
         ("z", 10.0): "z 10 deg"}


def _rows(stem: str) -> list[dict]:
    path = RESULTS / f"{stem}.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path} missing (run tools/regenerate_results.sh ONLY=placement)")
    with open(path) as fh:
        return [r for r in csv.DictReader(fh) if int(r["touches"]) == 20]


def _mean(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan


def main() -> int:
    try:
        data = {stem: _rows(stem) for stem in CONDITIONS}
    except FileNotFoundError as err:
        print(f"placement_table: error: {err}", file=sys.stderr)
        return 1
    shipped = next(iter(CONDITIONS))
    print("| placement | objects | n | CD30k | F@1% | CD30k / known | centre (mm) | "
          "size (%) | yaw (deg, mugs + cameras) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for split, split_label in SPLITS.items():
        refs = {stem: {r["object"]: r for r in data[stem] if r["split"] == split}
                for stem in (shipped, BEFORE)}
        for stem, label in CONDITIONS.items():
            ref = refs[REFERENCE.get(stem, shipped)]
            rows = [r for r in data[stem] if r["split"] == split and r["object"] in ref]
            if not rows:
                continue
            f = lambda key, rs=rows: [float(r[key]) for r in rs]  # noqa: E731
            cd, ref_cd = _mean(f("chamfer_distance_30k")), _mean(
                [float(ref[r["object"]]["chamfer_distance_30k"]) for r in rows])
            yaw = [float(r["placement_yaw_error_deg"]) for r in rows
                   if r["category"] in YAW_VISIBLE]
            print(f"| {label} | {split_label} | {len(rows)} | {cd:.5f} | "
                  f"{_mean(f('fscore_1pct')):.3f} | {cd / ref_cd:.1f}x | "
                  f"{_mean(f('placement_position_error_mm')):.1f} | "
                  f"{_mean(np.abs(f('placement_scale_error_pct'))):.1f} | {_mean(yaw):.0f} |")
    print()
    return pose_estimate_table()


def pose_estimate_table() -> int:
    """The pose-sensitivity rows, known placement vs estimate + tilt, the same objects."""
    try:
        estimate, known = _rows("pose_sensitivity_estimate"), _rows("pose_sensitivity_unseen")
    except FileNotFoundError as err:
        print(f"placement_table: error: {err}", file=sys.stderr)
        return 1

    def pick(rows: list[dict], pose: tuple[str, float]) -> dict[str, dict]:
        return {r["object"]: r for r in rows
                if (r["rotation_axis"], float(r["rotation_deg"])) == pose}

    objects = set(pick(estimate, ("none", 0.0))) & set(pick(known, ("none", 0.0)))
    base = _mean([float(pick(known, ("none", 0.0))[o]["chamfer_distance_30k"]) for o in objects])
    print(f"Pose sensitivity, {len(objects)} unseen objects, 20 touches, known placement vs "
          "estimate with a free tilt:")
    print()
    print("| pose | known: CD30k | F@1% | CD30k / canonical known | estimate + tilt: CD30k | "
          "F@1% | CD30k / canonical known | tilt fitted (deg) |")
    print("|---|---|---|---|---|---|---|---|")
    for pose, label in POSES.items():
        k, e = pick(known, pose), pick(estimate, pose)
        common = sorted(objects & set(k) & set(e))
        if not common:
            continue
        cells = []
        for rows in (k, e):
            cd = _mean([float(rows[o]["chamfer_distance_30k"]) for o in common])
            cells.append(f"{cd:.5f} | {_mean([float(rows[o]['fscore_1pct']) for o in common]):.3f}"
                         f" | {cd / base:.2f}x")
        tilt = _mean([float(e[o]["placement_tilt_error_deg"]) for o in common])
        print(f"| {label} | {cells[0]} | {cells[1]} | {tilt:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
