#!/usr/bin/env python3
"""Markdown tables of docs/results.md's real-object section, from the CSVs in docs/results/.

    python tools/real_object_tables.py            # prints the tables (paste into results.md)

Reads real_test_cnn_accessible.csv (the shipped prior and fit), real_test_<model>.csv /
unseen_<model>.csv for each experiment prior that tools/regenerate_results.sh evaluated, the
*_shipped_before.csv rows of the configuration shipped until the real-train prior (kept from its
own regeneration), unseen_cnn_accessible.csv (the main table) for the chain's 20-touch means, and
prior_ceiling_real_test.csv (tools/prior_ceiling.py) for the per-object table's ceiling columns.
Means over objects; "±" is the population std (numpy's default).
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"
PRIORS = {  # CSV stem -> label (prior, fit)
    "real_test_shipped_before": "procedural prior, warm chain (shipped before)",
    "real_test_deepsdf_cpu_real": "procedural + real train, warm chain",
    "real_test_deepsdf_cpu_real_aug": "procedural + real train + augmentation, warm chain",
    "real_test_deepsdf_cpu_procedural": "procedural prior, cold restarts + 3 codes",
    "real_test_cnn_accessible": "**shipped**: procedural + real train, cold restarts + 3 codes",
    "real_test_thin_walls": "the same, 0.5 mm inward offset (ablations/recon_thin_walls.yaml)",
}
UNSEEN = {  # one cold fit at 20 touches (evaluate --touches 20), the same for every prior
    "unseen_cold_fit_shipped_before": "procedural prior, mean code (shipped before)",
    "unseen_deepsdf_cpu_real": "procedural + real train, mean code",
    "unseen_deepsdf_cpu_real_aug": "procedural + real train + augmentation, mean code",
    "unseen_deepsdf_cpu_procedural": "procedural prior, mean code + 3 training codes",
    "unseen_cold_fit": "**shipped**: procedural + real train, mean code + 3 training codes",
}
BY_CATEGORY = ("real_test_shipped_before", "real_test_cnn_accessible")  # per-category tables


def rows(stem: str) -> list[dict]:
    path = RESULTS / f"{stem}.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        out = []
        for r in csv.DictReader(fh):
            for k, v in r.items():
                try:
                    r[k] = float(v)
                except (TypeError, ValueError):
                    pass
            out.append(r)
        return out


def mean(values: list[float]) -> float:
    v = [x for x in values if isinstance(x, float) and math.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def by_touches(data: list[dict], metric: str, digits: int) -> list[str]:
    touches = sorted({int(r["touches"]) for r in data})
    cats = sorted({r["category"] for r in data})
    lines = ["| category | " + " | ".join(f"{t}" for t in touches) + " |",
             "|---|" + "---|" * len(touches)]
    for cat in [*cats, "mean"]:
        cells = []
        for t in touches:
            v = [r[metric] for r in data if int(r["touches"]) == t
                 and (cat == "mean" or r["category"] == cat)]
            cells.append(f"{mean(v):.{digits}f}")
        name = "**mean**" if cat == "mean" else cat
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def per_object_lines(at20: list[dict]) -> list[str]:
    """Per object at 20 touches, beside the prior's ceiling (tools/prior_ceiling.py: the fit to
    dense SDF samples of the true shape) and the nearest training code, when that CSV is there."""
    ceiling = {r["object"]: r for r in rows("prior_ceiling_real_test")}
    if not ceiling:
        lines = ["Per object, shipped prior, 20 touches:", "",
                 "| object | category | CD30k | F@1% |", "|---|---|---|---|"]
        for r in sorted(at20, key=lambda r: (r["category"], r["object"])):
            lines.append(f"| {r['object']} | {r['category']} | {r['chamfer_distance_30k']:.5f} | "
                         f"{r['fscore_1pct']:.3f} |")
        return lines
    lines = ["Per object, shipped prior, 20 touches, beside what the prior can express (its fit "
             "to dense SDF samples\nof the true shape, `tools/prior_ceiling.py`) and the nearest "
             "training shape (the training code that\nbest explains those samples):", "",
             "| object | category | CD30k | F@1% | ceiling CD30k | ceiling F@1% | nearest F@1% |",
             "|---|---|---|---|---|---|---|"]
    keys = ("chamfer_distance_30k", "fscore_1pct")
    ordered = sorted(at20, key=lambda r: (r["category"], r["object"]))
    for r in ordered:
        c = ceiling.get(r["object"], {})
        lines.append(f"| {r['object']} | {r['category']} | {r[keys[0]]:.5f} | {r[keys[1]]:.3f} | "
                     f"{c.get(keys[0], math.nan):.5f} | {c.get(keys[1], math.nan):.3f} | "
                     f"{c.get('nearest_fscore_1pct', math.nan):.3f} |")
    both = [r for r in ordered if r["object"] in ceiling]
    cells = [mean([r[k] for r in both]) for k in keys] + [
        mean([ceiling[r["object"]][k] for r in both]) for k in (*keys, "nearest_fscore_1pct")]
    lines.append(f"| **mean** ({len(both)}) | | {cells[0]:.5f} | {cells[1]:.3f} | {cells[2]:.5f} | "
                 f"{cells[3]:.3f} | {cells[4]:.3f} |")
    return lines


def main() -> int:
    shipped = rows("real_test_cnn_accessible")
    if not shipped:
        print(f"no {RESULTS}/real_test_cnn_accessible.csv: run tools/regenerate_results.sh",
              file=sys.stderr)
        return 1
    out = ["Mean F@1% (30000 samples) at 10, 20 and 40 touches and CD30k at 20 touches, real "
           "test split:", "",
           "| prior | F@1% 10 | F@1% 20 | F@1% 40 | CD30k 20 | CD30k floor |", "|---|---|---|---|---|---|"]
    for stem, label in PRIORS.items():
        data = rows(stem)
        if not data:
            continue
        f = {t: mean([r["fscore_1pct"] for r in data if int(r["touches"]) == t])
             for t in (10, 20, 40)}
        cd = mean([r["chamfer_distance_30k"] for r in data if int(r["touches"]) == 20])
        floor = mean([r["chamfer_floor_30k"] for r in data if int(r["touches"]) == 20])
        out.append(f"| {label} | {f[10]:.3f} | {f[20]:.3f} | {f[40]:.3f} | {cd:.5f} | "
                   f"{floor:.5f} |")
    main_table = [r for r in rows("unseen_cnn_accessible") if int(r["touches"]) == 20]
    out += ["", "Unseen procedural objects (30), one cold fit at 20 touches (`--touches 20`; the "
            f"warm chain of the main table scores {mean([r['fscore_1pct'] for r in main_table]):.3f}"
            f" / {mean([r['chamfer_distance_30k'] for r in main_table]):.5f} with the shipped "
            "prior):", "",
            "| prior | F@1% | CD30k |", "|---|---|---|"]
    for stem, label in UNSEEN.items():
        data = [r for r in rows(stem) if int(r["touches"]) == 20]
        if data:
            out.append(f"| {label} | {mean([r['fscore_1pct'] for r in data]):.3f} | "
                       f"{mean([r['chamfer_distance_30k'] for r in data]):.5f} |")
    for stem in BY_CATEGORY:
        data, label = rows(stem), PRIORS[stem]
        if not data:
            continue
        out += ["", f"{label}: F@1% by category and touches:", "",
                *by_touches(data, "fscore_1pct", 3), "",
                f"{label}: CD30k by category and touches:", "",
                *by_touches(data, "chamfer_distance_30k", 5)]
    out += ["", "Shipped prior, 20 touches, CD at each sample count beside its floor:", "",
            "| category | CD 2048 | floor 2048 | CD 10k | floor 10k | CD 30k | floor 30k | F@1% |",
            "|---|---|---|---|---|---|---|---|"]
    at20 = [r for r in shipped if int(r["touches"]) == 20]
    groups: dict = defaultdict(list)
    for r in at20:
        groups[r["category"]].append(r)
    groups["**mean**"] = at20
    for cat, group in groups.items():
        cells = [mean([r[k] for r in group]) for k in (
            "chamfer_distance", "chamfer_floor", "chamfer_distance_10k", "chamfer_floor_10k",
            "chamfer_distance_30k", "chamfer_floor_30k")]
        out.append(f"| {cat} | " + " | ".join(f"{c:.5f}" for c in cells)
                   + f" | {mean([r['fscore_1pct'] for r in group]):.3f} |")
    out += ["", *per_object_lines(at20)]
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
