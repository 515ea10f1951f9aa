#!/usr/bin/env python3
"""Tables and figure of docs/results.md's "Active touch" section, from docs/results/.

    python tools/active_touch_table.py [--figure docs/figures/active_vs_random.png]
    python tools/active_touch_table.py --compare active_active_unseen_4cm active_active_unseen

Reads active_<strategy>_<split><variant>.csv (evaluate --strategy random|active --fit-every-touch
at 1/5/10/20 touches, seed 0; variant "" the shipped prior and fit, "_1cm" active candidates
1 cm from the touches as shipped until session 23 and "_4cm" 4 cm (both beside the shipped
random runs), "_seed1" and "_seed2" the shipped prior and fit on seeds 1 and 2, "_seeds0-2"
seeds 0-2 together, "_1005-1008" 24 more procedural objects on which no active-touch choice
was made and "_1000-1008" those with the first 12 (procedural only), "_uniform*" the control
(active's candidates in a random order, ablations/recon_active_uniform.yaml), "_small_pool*"
the candidate pool shipped until session 31, 5x smaller, with 16 targets considered per touch
(recon_active_small_pool.yaml with touch_active_small_pool.yaml; the variants before it, _1cm,
_4cm, _uniform*, were made beside that rule), "_before"
the configuration shipped before the real-object prior; commands in
tools/regenerate_results.sh, steps active_*)
and prints, per variant and object set, the mean CD30k and F@1% of each strategy at each touch
count over the objects both strategies finished, then the issue's two goals: active's touch
count that reaches random's 20-touch mean F@1%, and active's CD30k at 10 touches against
random's, each with a 95 % interval from a bootstrap over the objects (an object's seeds
resampled together: they share a shape, so they are not independent draws), which says whether
a goal's verdict would survive other objects of the same kinds. The figure has one row per
variant and one panel per object set and metric, both strategies' mean curves in each.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"
SPLITS = {"unseen": "unseen procedural", "real_test": "real test"}
VARIANTS = {"": "shipped prior and fit",
            "_seed1": "shipped prior and fit, seed 1",
            "_seed2": "shipped prior and fit, seed 2",
            "_seeds0-2": "shipped prior and fit, seeds 0, 1 and 2",
            "_1cm": "1 cm spacing (shipped before session 23)",
            "_4cm": "4 cm spacing (not shipped)",
            "_before": "procedural prior, warm chain (shipped before)",
            "_1005-1008": "shipped, instances 1005-1008",
            "_1000-1008": "shipped, instances 1000-1001 + 1005-1008",
            "_uniform": "control: the same candidates in a random order",
            "_uniform_1005-1008": "control: random order, instances 1005-1008",
            "_uniform_1000-1008": "control: random order, instances 1000-1001 + 1005-1008",
            "_small_pool": "the small pool, 16 targets (shipped before session 31)",
            "_small_pool_1005-1008": "small pool, 16 targets, instances 1005-1008",
            "_small_pool_1000-1008": "small pool, 16 targets, instances 1000-1001 + 1005-1008",
            "_small_pool_seed1": "small pool, 16 targets, seed 1",
            "_small_pool_seed2": "small pool, 16 targets, seed 2",
            "_small_pool_seeds0-2": "small pool, 16 targets, seeds 0, 1 and 2"}
# a variant run on some object sets only (there are no more real test meshes)
SPLITS_OF = {"_1005-1008": ("unseen",), "_1000-1008": ("unseen",),
             "_uniform_1005-1008": ("unseen",), "_uniform_1000-1008": ("unseen",),
             "_small_pool_1005-1008": ("unseen",),
             "_small_pool_1000-1008": ("unseen",)}
# a variant that changes only where active touches go shares the shipped random runs
RANDOM_OF = {"_1cm": "", "_4cm": "", "_uniform": "", "_uniform_1005-1008": "_1005-1008",
             "_small_pool": "", "_small_pool_1005-1008": "_1005-1008",
             "_small_pool_seed1": "_seed1", "_small_pool_seed2": "_seed2"}
# a variant that is the runs of other variants together (one configuration, several seeds)
COMBINED = {"_seeds0-2": ("", "_seed1", "_seed2"), "_1000-1008": ("", "_1005-1008"),
            "_uniform_1000-1008": ("_uniform", "_uniform_1005-1008"),
            "_small_pool_1000-1008": ("_small_pool", "_small_pool_1005-1008"),
            "_small_pool_seeds0-2": ("_small_pool", "_small_pool_seed1", "_small_pool_seed2")}
STRATEGIES = ("random", "active")
BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED = 10000, 0
METRICS = {"chamfer_distance_30k": "CD30k", "fscore_1pct": "F@1%"}


def _splits(variant: str) -> tuple[str, ...]:
    return SPLITS_OF.get(variant, tuple(SPLITS))


def _paths(strategy: str, split: str, variant: str) -> list[Path]:
    """The CSVs of one strategy's runs on one object set under a variant."""
    if variant in COMBINED:
        return [p for part in COMBINED[variant] for p in _paths(strategy, split, part)]
    if strategy == "random":
        variant = RANDOM_OF.get(variant, variant)
    return [RESULTS / f"active_{strategy}_{split}{variant}.csv"]


def _read(path: Path) -> dict[tuple, dict[str, float]]:
    """(object, seed, touches) -> metric values of one results CSV (NaN for an empty value)."""
    with open(path) as fh:
        return {(row["object"], row["seed"], int(row["touches"])):
                {k: float(row[k]) if row[k] not in ("", "None") else math.nan for k in METRICS}
                for row in csv.DictReader(fh)}


def load(split: str, variant: str = "") -> dict[str, dict[tuple, dict[int, dict[str, float]]]]:
    """strategy -> (object, seed) -> touches -> metric values (runs both strategies have)."""
    data: dict = {}
    for strategy in STRATEGIES:
        table: dict = defaultdict(dict)
        for path in _paths(strategy, split, variant):
            if not path.is_file():
                raise FileNotFoundError(f"{path} missing (run ONLY=active "
                                        "tools/regenerate_results.sh)")
            for (obj, seed, touches), values in _read(path).items():
                table[obj, seed][touches] = values
        data[strategy] = table
    common = set.intersection(*(set(t) for t in data.values()))
    return {s: {o: t for o, t in data[s].items() if o in common} for s in STRATEGIES}


def means(table: dict, metric: str) -> dict[int, float]:
    """touches -> mean over objects (objects lacking that touch count are left out)."""
    counts = sorted({n for per in table.values() for n in per})
    return {n: float(np.nanmean([per[n][metric] for per in table.values() if n in per]))
            for n in counts}


def object_bootstrap(runs: list[tuple], statistic, resamples: int = BOOTSTRAP_RESAMPLES,
                     seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """The 95 % percentile interval of statistic(weights) over resamples of the objects.

    runs: the (object, seed) keys; statistic maps run weights (resamples, runs) -- how often
    each run's object was drawn -- to one value per resample.
    """
    objects = sorted({obj for obj, _ in runs})
    index = np.array([objects.index(obj) for obj, _ in runs])
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(objects), size=(resamples, len(objects)))
    counts = np.stack([np.bincount(d, minlength=len(objects)) for d in draws])
    values = statistic(counts[:, index].astype(float))
    low, high = np.nanpercentile(values, [2.5, 97.5])
    return float(low), float(high)


def _weighted_mean(weights: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Mean of values (runs,) under each row of weights (resamples, runs), NaN runs left out."""
    w = np.where(np.isnan(values), 0.0, weights)
    return (w @ np.nan_to_num(values)) / w.sum(axis=1)


def report(data: dict, label: str) -> None:
    """The markdown table of one object set and the two goals."""
    counts = sorted(means(data["random"], "fscore_1pct"))
    objects, seeds = ({key[i] for key in data["random"]} for i in (0, 1))
    what = f"{len(objects)} objects" + (f" x {len(seeds)} seeds" if len(seeds) > 1 else "")
    print(f"\n{label} ({what}), mean over {'runs' if len(seeds) > 1 else 'objects'}:\n")
    print("| strategy | metric | " + " | ".join(f"{n} touches" for n in counts) + " |")
    print("|---|---|" + "---|" * len(counts))
    for metric, name in METRICS.items():
        for strategy in STRATEGIES:
            m = means(data[strategy], metric)
            digits = 3 if metric.startswith("fscore") else 5
            print(f"| {strategy} | {name} | " + " | ".join(f"{m[n]:.{digits}f}" for n in counts)
                  + " |")
    rand_f, act_f = means(data["random"], "fscore_1pct"), means(data["active"], "fscore_1pct")
    rand_cd = means(data["random"], "chamfer_distance_30k")
    act_cd = means(data["active"], "chamfer_distance_30k")
    top = max(counts)
    reach = next((n for n in counts if act_f[n] >= rand_f[top]), None)
    met = reach is not None and reach <= 10
    print(f"\ngoal 1: random's {top}-touch mean F@1% {rand_f[top]:.3f} is reached by active at "
          + (f"{reach} touches (F@1% {act_f[reach]:.3f})" if reach else "no touch count")
          + f" (goal: <= 10 touches: {'met' if met else 'not met'})")
    runs = sorted(data["random"])

    def column(strategy: str, touches: int, metric: str) -> np.ndarray:
        return np.array([data[strategy][run].get(touches, {}).get(metric, math.nan)
                         for run in runs])

    if 10 in counts:
        a_f, r_f = column("active", 10, "fscore_1pct"), column("random", top, "fscore_1pct")
        low, high = object_bootstrap(runs, lambda w: _weighted_mean(w, a_f)
                                     - _weighted_mean(w, r_f))
        print(f"  95 % interval over objects: active's F@1% at 10 touches minus random's at "
              f"{top}: {low:+.3f} to {high:+.3f}")
        below = 100 * (1 - act_cd[10] / rand_cd[10])
        print(f"goal 2: CD30k at 10 touches, active {act_cd[10]:.5f} vs random "
              f"{rand_cd[10]:.5f}: active {abs(below):.1f} % {'below' if below >= 0 else 'above'}"
              f" random's (goal: >= 30 % below: {'met' if below >= 30 else 'not met'})")
        a_cd = column("active", 10, "chamfer_distance_30k")
        r_cd = column("random", 10, "chamfer_distance_30k")
        low, high = object_bootstrap(runs, lambda w: 100 * (1 - _weighted_mean(w, a_cd)
                                                              / _weighted_mean(w, r_cd)))
        print(f"  95 % interval over objects: active's CD30k at 10 touches {low:.1f} to "
              f"{high:.1f} % below random's")


def _rows(name: str) -> dict[tuple, dict[str, float]]:
    """(object, seed, touches) -> metric values of one CSV in docs/results/, or of several
    joined by "+" (one configuration's runs on several seeds or object sets)."""
    rows: dict[tuple, dict[str, float]] = {}
    for part in name.split("+"):
        path = RESULTS / f"{part}.csv"
        if not path.is_file():
            raise FileNotFoundError(f"{path} missing")
        more = _read(path)
        if rows.keys() & more.keys():
            raise ValueError(f"{part} repeats runs of {name}: {sorted(rows.keys() & more.keys())[0]}")
        rows.update(more)
    return rows


def compare(first: str, second: str, touches: int = 10) -> None:
    """Two sets of runs paired on their common (object, seed): F@1% difference and how far the
    first's CD30k is below the second's at `touches`, each with its 95 % object interval."""
    a, b = _rows(first), _rows(second)
    runs = sorted({(obj, seed) for obj, seed, n in a if n == touches and (obj, seed, n) in b})
    if not runs:
        raise ValueError(f"{first} and {second} share no run at {touches} touches")

    def column(rows: dict, metric: str) -> np.ndarray:
        return np.array([rows[obj, seed, touches][metric] for obj, seed in runs])

    fa, fb = column(a, "fscore_1pct"), column(b, "fscore_1pct")
    ca, cb = column(a, "chamfer_distance_30k"), column(b, "chamfer_distance_30k")
    one = np.ones((1, len(runs)))
    df = float((_weighted_mean(one, fa) - _weighted_mean(one, fb))[0])
    below = float(100 * (1 - _weighted_mean(one, ca) / _weighted_mean(one, cb))[0])
    low, high = object_bootstrap(runs, lambda w: _weighted_mean(w, fa) - _weighted_mean(w, fb))
    low2, high2 = object_bootstrap(runs, lambda w: 100 * (1 - _weighted_mean(w, ca)
                                                          / _weighted_mean(w, cb)))
    print(f"{first} against {second}, {len(runs)} runs at {touches} touches: F@1% {df:+.3f} "
          f"({low:+.3f} to {high:+.3f}); CD30k {below:.1f} % below ({low2:.1f} to {high2:.1f} %)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, default=None, help="write the curves here (PNG)")
    parser.add_argument("--compare", nargs=2, metavar=("FIRST", "SECOND"), default=None,
                        help="instead: two CSV names of docs/results/ (no .csv; several joined "
                        "by +) paired by run, at 10 touches, with 95 %% object intervals")
    args = parser.parse_args(argv)
    if args.compare:
        try:
            compare(*args.compare)
        except (FileNotFoundError, ValueError) as err:
            print(f"active_touch_table: error: {err}", file=sys.stderr)
            return 1
        return 0
    found = [v for v in VARIANTS if all(p.is_file() for s in STRATEGIES for split in _splits(v)
                                        for p in _paths(s, split, v))]
    if "" not in found:
        print(f"active_touch_table: error: {RESULTS}/active_*.csv missing (run ONLY=active "
              "tools/regenerate_results.sh)", file=sys.stderr)
        return 1
    every = {v: {split: load(split, v) for split in _splits(v)} for v in found}
    for variant, per_split in every.items():
        for split in per_split:
            label = SPLITS[split]
            report(per_split[split], f"{label}, {VARIANTS[variant]}")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(every), 4, figsize=(16, 3.6 * len(every)), squeeze=False)
        for row, (variant, per_split) in enumerate(every.items()):
            for i, (split, label) in enumerate(SPLITS.items()):
                if split not in per_split:
                    for j in range(len(METRICS)):
                        axes[row, 2 * i + j].axis("off")
                    continue
                for j, (metric, name) in enumerate(METRICS.items()):
                    ax = axes[row, 2 * i + j]
                    for strategy, style in zip(STRATEGIES, ("o--", "s-"), strict=True):
                        m = means(per_split[split][strategy], metric)
                        ax.plot(list(m), list(m.values()), style, label=strategy)
                    ax.set_xscale("log")
                    if metric.startswith("chamfer"):
                        ax.set_yscale("log")
                    ax.set_xticks(list(m), [str(n) for n in m])
                    ax.set_xlabel("touches")
                    ax.set_title(f"{label}: {name}\n({VARIANTS[variant]})", fontsize=9)
                    ax.grid(alpha=0.3)
                    ax.legend()
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=110)
        print(f"\nfigure -> {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
