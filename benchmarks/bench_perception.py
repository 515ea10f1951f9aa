"""Perception speed: per-contact latency (batch 1) and batched throughput, CNN vs baselines.

Inputs are synthetic 256 x 256 penetration maps (planes and spheres pressed into the skin); the
CNN is the Table-1 network, from --model-dir or freshly initialised (speed does not depend on
the weights). Each timing is the median of --repeats calls of PatchPredictor.predict (input
checks, inference, chart sampling, world transform: the whole per-contact cost).

    python benchmarks/bench_perception.py --threads 2
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence

import numpy as np
import torch
from touchsdf_perception.cnn_config import load_run_config
from touchsdf_perception.patches import PatchConfig
from touchsdf_perception.predictor import PatchPredictor
from touchsdf_perception.sensor import TacTipGeometry
from touchsdf_perception.synthetic_touches import SyntheticTouchDataset
from touchsdf_perception.touch_cnn import TouchCNN, save_touch_cnn


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up (allocations, oneDNN kernels)
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--model-dir", help="trained touch CNN (default: random Table-1 weights)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--points", type=int, default=500, help="surface points per patch")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    model_dir = args.model_dir
    if model_dir is None:
        model_dir = tempfile.mkdtemp(prefix="bench_touch_cnn_")
        torch.manual_seed(0)
        save_touch_cnn(TouchCNN(load_run_config("paper").model).eval(),
                       {"config": {"name": "bench"}}, model_dir)
    geometry = TacTipGeometry()
    cfg = PatchConfig(num_surface_points=args.points)
    try:
        predictors = {
            "cnn": PatchPredictor("cnn", model_dir, geometry, cfg),
            "analytic": PatchPredictor("analytic", None, geometry, cfg),
            "flat_disc": PatchPredictor("flat_disc", None, geometry, cfg),
        }
    except ValueError as exc:
        print(f"bench_perception: error: {exc}", file=sys.stderr)
        return 2
    data = SyntheticTouchDataset(16, seed=7)
    items = [data[i] for i in range(16)]
    images = np.stack([it["image"] for it in items]).astype(np.float32)
    poses = np.stack([it["sensor_pose"] for it in items])
    batches = (1, 4, 16)
    print(f"perception benchmark: {args.threads} threads, {args.points} points per patch, "
          f"torch {torch.__version__}, median of {args.repeats}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'mode':<10}" + "".join(f"{f'batch {b} ms':>13}{'per contact':>13}" for b in batches)
          + f"{'contacts/s @16':>16}")
    per_contact: dict[str, dict[int, float]] = {}
    for name, pred in predictors.items():
        row, per_contact[name] = f"{name:<10}", {}
        for b in batches:
            ms = _median_ms(lambda pred=pred, b=b: pred.predict(images[:b], poses[:b]),
                            args.repeats)
            per_contact[name][b] = ms / b
            row += f"{ms:>13.2f}{ms / b:>13.2f}"
        print(row + f"{1e3 / per_contact[name][16]:>16.0f}")
    cnn, ana = per_contact["cnn"], per_contact["analytic"]
    print("ratios:")
    print(f"  cnn / analytic per-contact latency, batch 1: {cnn[1] / ana[1]:.2f}x")
    print(f"  cnn / analytic per-contact cost, batch 16: {cnn[16] / ana[16]:.2f}x")
    print(f"  cnn batching gain (per contact, batch 1 / batch 16): {cnn[1] / cnn[16]:.2f}x")
    print(f"  analytic batching gain (batch 1 / batch 16): {ana[1] / ana[16]:.2f}x")
    print(f"  load average at the end {os.getloadavg()[0]:.2f} (other processes inflate timings)")
    goal = "meets" if cnn[1] < 10.0 else "MISSES"
    print(f"  cnn per-contact latency {cnn[1]:.2f} ms {goal} the 10 ms goal")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
