"""evaluate's report: CSV rows of a run, the summary tables and the figures (no torch, no ROS).

Split out of evaluate.py so the tables can be recomputed from a results CSV alone (tools/ and
tests/test_doc_figures.py do); evaluate re-exports every name.
"""

from __future__ import annotations

import functools
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

TOUCH_COUNTS = (1, 5, 10, 20, 40)
METRICS = ("chamfer_distance", "chamfer_distance_10k", "chamfer_distance_30k", "chamfer_floor",
           "chamfer_floor_10k", "chamfer_floor_30k", "fscore_1pct", "fscore_2pct")
BASELINES = ("points", "convex_hull", "nearest_training_shape")


@functools.lru_cache(maxsize=1)
def _real_splits() -> dict[str, str]:
    from touchsdf_objects.mesh_sources import real_objects

    return {o.spec: o.split for o in real_objects()}


def split_of(object_id: str) -> str:
    """'seen' (training instances 0-499), 'unseen' (1000+), 'real-train' / 'real-test' (the
    catalogued real meshes, config/real_objects.yaml) or 'other'."""
    base = object_id.split("@", 1)[0]
    if base in _real_splits():
        return f"real-{_real_splits()[base]}"
    tail = object_id.rsplit(":", 1)[-1]
    instance = int(tail) if ":" in object_id and tail.isdigit() else -1
    return "seen" if 0 <= instance < 500 else ("unseen" if instance >= 1000 else "other")


def load_gallery_entry(path: Path, run: dict):
    """GalleryEntry of a run saved by save_gallery_data (CD of its last touch count)."""
    from touchsdf_bringup.figures import GalleryEntry

    with np.load(path) as d:
        patches = np.split(d["patch_points"], np.cumsum(d["patch_sizes"])[:-1])
        cd = run["curve"][-1]["chamfer_distance"] if run["curve"] else None
        name = run["object"]
        if run.get("rotation_axis", "none") != "none":
            name += f" ({run['rotation_axis']} {run['rotation_deg']:g} deg)"
        return GalleryEntry(f"{name}, {run['touches_used']} touches",
                            (d["truth_vertices"], d["truth_faces"]), patches,
                            (d["mesh_vertices"], d["mesh_faces"]), cd)


def gallery_path(run_json: Path) -> Path:
    return run_json.with_name(run_json.stem + ".gallery.npz")


def rows_of(run: dict) -> list[dict]:
    """CSV rows (one per touch count) of one run's metrics."""
    split = split_of(run["object"])
    rows = []
    for entry in run["curve"]:
        row = {"object": run["object"], "category": run["category"], "split": split,
               "seed": run["seed"], "mode": run["mode"],
               "rotation_axis": run.get("rotation_axis", "none"),
               "rotation_deg": run.get("rotation_deg", 0.0),
               "deepsdf_model": run.get("deepsdf_model", ""),
               "fit_precision": run.get("fit_precision", ""),
               "mesh_precision": run.get("mesh_precision", ""),
               "cnn_model": run.get("cnn_model", ""),
               "placement": run.get("placement", "known"),
               "placement_error": run.get("placement_error", "none"),
               "strategy": run.get("strategy", "random"),
               "fit_every_touch": run.get("fit_every_touch", False),
               "image_noise_m": run.get("image_noise_m", 0.0),
               "segment_contact": run.get("segment_contact", True),
               "touches": entry["touches"]}
        row.update({k: v for k, v in entry.items() if k != "touches"})
        rows.append(row)
    return rows


def summarise(rows: list[dict], metric: str = "chamfer_distance_30k",
              digits: int | None = None) -> str:
    """Markdown table: mean +- std of metric per category (rows) and touch count (columns).

    The std is the population std (numpy's default, ddof 0) over the runs of a cell; ``digits``
    after the point (default: 3 for F-scores, 1 for placement errors, 5 for CDs).
    """
    if digits is None:
        digits = 3 if metric.startswith("fscore") else 1 if metric.startswith("placement") else 5
    touches = sorted({r["touches"] for r in rows})
    cats = sorted({r["category"] for r in rows})
    cell: dict = defaultdict(list)
    for r in rows:
        v = r.get(metric)
        if v is not None and math.isfinite(v):
            cell[(r["category"], r["touches"])].append(v)
            cell[("mean", r["touches"])].append(v)
    head = "| category | " + " | ".join(f"{t} touches" for t in touches) + " |"
    lines = [head, "|" + "---|" * (len(touches) + 1)]
    for cat in [*cats, "mean"]:
        vals = [cell.get((cat, t), []) for t in touches]
        text = [f"{np.mean(v):.{digits}f} ± {np.std(v):.{digits}f}" if v else "-" for v in vals]
        name = f"**{cat}**" if cat == "mean" else cat
        lines.append(f"| {name} | " + " | ".join(text) + " |")
    return "\n".join(lines)


def floor_line(rows: list[dict]) -> str:
    """The mean CD floors (two samplings of the true surface) at each sample count."""
    parts = []
    for n, key in ((2048, "chamfer_floor"), (10000, "chamfer_floor_10k"),
                   (30000, "chamfer_floor_30k")):
        v = [r[key] for r in rows if r.get(key) is not None and math.isfinite(r[key])]
        if v:
            parts.append(f"{np.mean(v):.5f} ({n} samples)")
    return ("Floors, what a perfect reconstruction would score (CD between two samplings of the "
            "true surface), mean over the runs: " + ", ".join(parts) + "." if parts else "")


def baseline_table(rows: list[dict], touches: int) -> str:
    """Markdown: DeepSDF vs each baseline at one touch count (mean CD and F@1%)."""
    sel = [r for r in rows if r["touches"] == touches]
    if not sel or f"{BASELINES[0]}_chamfer_distance" not in sel[0]:
        return ""

    def mean(key):
        v = [r[key] for r in sel if r.get(key) is not None and math.isfinite(r[key])]
        return (float(np.mean(v)), len(v)) if v else (float("nan"), 0)

    ours, _ = mean("chamfer_distance")
    lines = [f"| method ({touches} touches, {len(sel)} runs) | CD (2048) | F-score @1% | "
             "CD / DeepSDF's |", "|---|---|---|---|",
             f"| TouchSDF (DeepSDF, ours) | {ours:.4f} | {mean('fscore_1pct')[0]:.3f} | 1.00 |"]
    for b in BASELINES:
        cd, _ = mean(f"{b}_chamfer_distance")
        lines.append(f"| {b.replace('_', ' ')} | {cd:.4f} | {mean(f'{b}_fscore_1pct')[0]:.3f} | "
                     f"{cd / ours:.2f} |")
    return "\n".join(lines)


def rotation_label(axis: str, degrees: float) -> str:
    return "canonical" if axis == "none" else f"{axis} {degrees:g} deg"


def pose_table(rows: list[dict], touches: int, metric: str = "chamfer_distance") -> str:
    """Markdown: mean CD per rotation at one touch count and its ratio to the canonical pose.

    Over the objects and seeds that have both the rotated and the canonical run, so each ratio
    compares the same objects. The median of the per-object ratios is given too: one fit that
    lands in a poor latent can dominate a mean over a few objects. ``metric``: which CD column
    (2048 samples by default, as TouchSDF's Table 3; chamfer_distance_30k the headline).
    """
    sel = [r for r in rows if r["touches"] == touches and r.get(metric) is not None
           and math.isfinite(r[metric])]
    canonical = {(r["object"], r["seed"]): r for r in sel if r["rotation_axis"] == "none"}
    rotations = sorted({(r["rotation_axis"], r["rotation_deg"]) for r in sel} - {("none", 0.0)})
    if not canonical or not rotations:
        return ""
    digits = 4 if metric == "chamfer_distance" else 5
    name = {"chamfer_distance": "CD", "chamfer_distance_10k": "CD10k",
            "chamfer_distance_30k": "CD30k"}.get(metric, metric)
    cats = sorted({r["category"] for r in sel})
    lines = [f"| rotation ({touches} touches) | objects | mean {name} | mean {name} / canonical's | "
             f"median of {name} / canonical {name} | F@1% | " + " | ".join(cats) + " |",
             "|" + "---|" * (6 + len(cats))]
    for rot in [("none", 0.0), *rotations]:
        pairs = [(r, canonical[(r["object"], r["seed"])]) for r in sel
                 if (r["rotation_axis"], r["rotation_deg"]) == rot
                 and (r["object"], r["seed"]) in canonical]
        if not pairs:
            continue
        cd = float(np.mean([a[metric] for a, _ in pairs]))
        ref = float(np.mean([b[metric] for _, b in pairs]))
        ratio = float(np.median([a[metric] / b[metric] for a, b in pairs]))
        f1 = float(np.mean([a["fscore_1pct"] for a, _ in pairs]))
        per_cat = [[a[metric] for a, _ in pairs if a["category"] == c] for c in cats]
        cat_text = [f"{np.mean(v):.{digits}f}" if v else "-" for v in per_cat]
        lines.append(f"| {rotation_label(*rot)} | {len(pairs)} | {cd:.{digits}f} | "
                     f"{cd / ref:.2f} | {ratio:.2f} | {f1:.3f} | " + " | ".join(cat_text) + " |")
    return "\n".join(lines)


def gallery(runs: list[tuple[dict, Path]], path: Path, categories: list[str]) -> Path:
    """One object per category (lowest instance, first seed and rotation) as a gallery figure."""
    from touchsdf_bringup.figures import gallery_figure

    def order_key(item: tuple[dict, Path]) -> tuple:
        run = item[0]
        tail = run["object"].rsplit(":", 1)[-1]
        return (split_of(run["object"]), int(tail) if tail.isdigit() else -1, run["object"],
                run["seed"], run.get("rotation_axis", "none") != "none",
                run.get("rotation_axis", "none"), run.get("rotation_deg", 0.0))

    chosen: dict[str, tuple[dict, Path]] = {}
    for run, npz in sorted(runs, key=order_key):
        if run["category"] not in chosen and npz.is_file():
            chosen[run["category"]] = (run, npz)
    order = [c for c in categories if c in chosen] + sorted(set(chosen) - set(categories))
    entries = [load_gallery_entry(chosen[c][1], chosen[c][0]) for c in order]
    splits = sorted({split_of(chosen[c][0]["object"]) for c in order})
    title = f"TouchSDF reconstructions of {' and '.join(splits)} objects (normalised frame)"
    path.parent.mkdir(parents=True, exist_ok=True)
    return gallery_figure(path, entries, title)


def curve_figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    by_cat: dict = defaultdict(lambda: defaultdict(list))
    for r in rows:
        value = r.get("chamfer_distance_30k")
        if value is not None and math.isfinite(value):
            by_cat[r["category"]][r["touches"]].append(value)
    for cat, series in sorted(by_cat.items()):
        t = sorted(series)
        ax.plot(t, [np.mean(series[k]) for k in t], "o-", label=cat)
    ax.set_yscale("log")
    ax.set_xlabel("touches")
    ax.set_ylabel("Chamfer distance (30000 samples)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
