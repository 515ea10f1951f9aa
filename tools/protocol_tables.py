#!/usr/bin/env python3
"""Markdown tables of docs/results.md's protocol sections, from the CSVs in docs/results/.

    python tools/protocol_tables.py     # prints them (tests/test_doc_figures.py checks the doc)

The CD at 2048 samples beside TouchSDF's Table 1, seen vs unseen, accessible vs whole-surface
(mean CD30k and F@1% over the objects per touch count), the baselines at 20 touches (evaluate's
own baseline table) and the pose sensitivity at 20 touches (evaluate's pose table, CD30k), each
after the caption line it prints.
"""

from __future__ import annotations

import sys

from real_object_tables import mean, rows
from touchsdf_bringup.evaluate_report import baseline_table, pose_table, summarise

# TouchSDF's Table 1 (RA-L 2024), mean CD at 20 touches on its ShapeNet test objects
PAPER_CD_20 = {"bottle": 0.004, "bowl": 0.002, "camera": 0.011, "guitar": 0.002, "jar": 0.005,
               "mug": 0.003, "mean": 0.005}


def _typed(stem: str) -> list[dict]:
    data = rows(stem)
    for r in data:
        r["touches"] = int(r["touches"])
    return data


def _means_by_touches(label_stems: list[tuple[str, str]]) -> list[str]:
    """Rows of label | CD30k and F@1% per touch count, for each (label, CSV stem)."""
    sets = [(label, _typed(stem)) for label, stem in label_stems]
    touches = sorted({r["touches"] for _, data in sets for r in data})
    lines = ["| touches | " + " | ".join(str(t) for t in touches) + " |",
             "|---|" + "---|" * len(touches)]
    for metric, name, digits in (("chamfer_distance_30k", "CD30k", 5), ("fscore_1pct", "F@1%", 3)):
        for label, data in sets:
            cells = [mean([r[metric] for r in data if r["touches"] == t]) for t in touches]
            lines.append(f"| {label}, {name} | " + " | ".join(f"{c:.{digits}f}" for c in cells)
                         + " |")
    return lines


def cd2048_beside_paper(data: list[dict]) -> list[str]:
    """evaluate's mean ± std table of CD at 2048 samples (4 digits), the paper's values beside."""
    lines = summarise(data, "chamfer_distance", digits=4).splitlines()
    out = [lines[0] + " paper, 20 touches |", lines[1] + "---|"]
    for line in lines[2:]:
        cat = line.split("|")[1].strip().strip("*")
        out.append(line + f" {PAPER_CD_20.get(cat, '-')} |")
    return out


def main() -> int:
    main_rows = _typed("unseen_cnn_accessible")
    pose = _typed("pose_sensitivity_unseen")
    if not main_rows or not pose:
        print("no docs/results/unseen_cnn_accessible.csv or pose_sensitivity_unseen.csv: run "
              "tools/regenerate_results.sh", file=sys.stderr)
        return 1
    out = ["CD with 2048 samples (TouchSDF's measure), unseen objects, beside the paper's Table 1:",
           "", *cd2048_beside_paper(main_rows), "",
           "Baselines on the same touches (unseen objects):", "", baseline_table(main_rows, 20), "",
           "Seen (training instances 0-4) vs unseen (1000-1004), mean over 30 objects each:", "",
           *_means_by_touches([("seen", "seen_cnn_accessible"),
                               ("unseen", "unseen_cnn_accessible")]), "",
           "Arm-accessible vs whole-surface touches, unseen objects, mean over 30:", "",
           *_means_by_touches([("accessible", "unseen_cnn_accessible"),
                               ("whole surface", "unseen_cnn_whole_surface")]), "",
           "Pose sensitivity, 30 unseen objects per pose, 20 touches, one fit each:", "",
           pose_table(pose, 20, "chamfer_distance_30k")]
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
