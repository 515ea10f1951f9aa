"""evaluate: the paper's tables over many objects - reconstruct_object's pipeline in a loop.

    evaluate --categories bowl mug --instances 1000-1004 --touches 1 5 10 20 40 --seeds 0
             --output runs/eval_unseen [--workers 2] [--mode cnn] [--baselines]

One run per (object, seed) touches the object up to the largest touch count and scores the
warm-started reconstruction at every requested count (as the live graph would). Each run is
written to OUTPUT/runs/ as soon as it ends, so an interrupted evaluation resumes where it stopped.
Writes OUTPUT/results.csv (a row per object, seed and touch count), OUTPUT/summary.md (mean and std
per category) and OUTPUT/cd_vs_touches.png. Objects with instance < 500 are marked seen (training
objects), >= 1000 unseen.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

TOUCH_COUNTS = (1, 5, 10, 20, 40)
METRICS = ("chamfer_distance", "chamfer_distance_30k", "fscore_1pct", "fscore_2pct")
BASELINES = ("points", "convex_hull", "nearest_training_shape")


def parse_instances(text: str) -> list[int]:
    """'1000-1004' or '3' or '1,5,9' -> instance numbers."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        if not lo.isdigit() or (sep and not hi.isdigit()):
            raise ValueError(f"bad instance range {text!r} (use e.g. 1000-1004 or 3,7)")
        out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    return out


def run_key(spec: str, seed: int) -> str:
    return f"{spec.replace(':', '_').replace('/', '_')}__seed{seed}"


def _one_run(job: dict) -> dict:
    """Worker: one object and seed (a separate process; torch with one thread)."""
    import torch

    torch.set_num_threads(job["threads"])
    from touchsdf_recon.reconstructor import ReconConfig

    from touchsdf_bringup.reconstruct_object import _jsonable, run

    config = ReconConfig.from_yaml(job["recon_config"])
    import dataclasses

    config = dataclasses.replace(config, num_threads=job["threads"])
    result = run(job["object"], max(job["touches"]), job["seed"], mode=job["mode"],
                 accessible_only=job["accessible_only"],
                 arm="xarm6" if job["accessible_only"] else "none",
                 checkpoints=job["touches"], recon_config=config, progress=False,
                 baselines=job["baselines"])
    out = _jsonable(result.metrics)
    path = Path(job["out"])
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(out) + "\n")
    tmp.replace(path)
    return out


def rows_of(run: dict) -> list[dict]:
    """CSV rows (one per touch count) of one run's metrics."""
    instance = int(run["object"].rsplit(":", 1)[1]) if run["object"].rsplit(":", 1)[-1].isdigit() \
        else -1
    split = "seen" if 0 <= instance < 500 else ("unseen" if instance >= 1000 else "other")
    rows = []
    for entry in run["curve"]:
        row = {"object": run["object"], "category": run["category"], "split": split,
               "seed": run["seed"], "mode": run["mode"], "touches": entry["touches"]}
        row.update({k: v for k, v in entry.items() if k != "touches"})
        rows.append(row)
    return rows


def summarise(rows: list[dict], metric: str = "chamfer_distance") -> str:
    """Markdown table: mean +- std of metric per category (rows) and touch count (columns)."""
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
        text = [f"{np.mean(v):.4f} ± {np.std(v):.4f}" if v else "-" for v in vals]
        name = f"**{cat}**" if cat == "mean" else cat
        lines.append(f"| {name} | " + " | ".join(text) + " |")
    return "\n".join(lines)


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


def curve_figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    by_cat: dict = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["chamfer_distance"] is not None:
            by_cat[r["category"]][r["touches"]].append(r["chamfer_distance"])
    for cat, series in sorted(by_cat.items()):
        t = sorted(series)
        ax.plot(t, [np.mean(series[k]) for k in t], "o-", label=cat)
    ax.axhline(0.005, color="k", ls="--", lw=1, label="TouchSDF paper, 20 touches (0.005)")
    ax.set_yscale("log")
    ax.set_xlabel("touches")
    ax.set_ylabel("Chamfer distance (2048 samples)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--categories", nargs="+",
                        default=["bowl", "bottle", "camera", "jar", "guitar", "mug"])
    parser.add_argument("--instances", default="1000-1002", help="e.g. 1000-1004 (unseen)")
    parser.add_argument("--objects", nargs="*", default=[],
                        help="extra object specs or mesh files (added to categories x instances)")
    parser.add_argument("--touches", nargs="+", type=int, default=list(TOUCH_COUNTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--mode", choices=("cnn", "analytic", "flat_disc"), default="cnn")
    parser.add_argument("--whole-surface", action="store_true")
    parser.add_argument("--baselines", action="store_true", help="also score the baselines")
    parser.add_argument("--recon-config", default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        specs = [f"{c}:{i}" for c in args.categories for i in parse_instances(args.instances)]
        specs += args.objects
        if not specs or min(args.touches) < 1 or args.workers < 1:
            raise ValueError("need objects, touch counts >= 1 and workers >= 1")
    except ValueError as err:
        print(f"evaluate: error: {err}", file=sys.stderr)
        return 2
    runs_dir = args.output / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    jobs, done = [], []
    for spec in specs:
        for seed in args.seeds:
            out = runs_dir / f"{run_key(spec, seed)}.json"
            if out.is_file():
                done.append(json.loads(out.read_text()))
                continue
            jobs.append({"object": spec, "seed": seed, "touches": sorted(args.touches),
                         "mode": args.mode, "accessible_only": not args.whole_surface,
                         "baselines": args.baselines, "recon_config": args.recon_config,
                         "threads": 1 if args.workers > 1 else 2, "out": str(out)})
    from tqdm import tqdm

    started, failures = time.perf_counter(), []
    with tqdm(total=len(jobs) + len(done), initial=len(done), desc="evaluate",
              unit="run") as bar:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = {pool.submit(_one_run, job): job for job in jobs}
            for future in as_completed(futures):
                job = futures[future]
                try:
                    done.append(future.result())
                except Exception as err:  # noqa: BLE001 - one object failing is reported
                    failures.append(f"{job['object']} seed {job['seed']}: {err}")
                bar.update(1)
    rows = [row for run in done for row in rows_of(run)]
    if not rows:
        print("evaluate: error: no run succeeded: " + "; ".join(failures), file=sys.stderr)
        return 1
    with open(args.output / "results.csv", "w", newline="") as fh:
        keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("object",
                      "category", "split", "seed", "mode", "touches"), k))
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    summary = [f"# Evaluation ({len(done)} runs, mode {args.mode}, "
               f"{'whole surface' if args.whole_surface else 'accessible'} touches)", "",
               "Chamfer distance (2048 samples, normalised frame), mean ± std:", "",
               summarise(rows), "", "F-score at 1 % of the diagonal:", "",
               summarise(rows, "fscore_1pct")]
    table = baseline_table(rows, 20 if 20 in args.touches else max(args.touches))
    if table:
        summary += ["", "Baselines on the same touches:", "", table]
    if failures:
        summary += ["", "Failed runs:", *[f"- {f}" for f in failures]]
    (args.output / "summary.md").write_text("\n".join(summary) + "\n")
    curve_figure(rows, args.output / "cd_vs_touches.png")
    print("\n".join(summary))
    print(f"\nevaluate: {len(jobs)} new run(s) in {time.perf_counter() - started:.0f} s -> "
          f"{args.output}/results.csv, summary.md, cd_vs_touches.png")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
