"""Shape metrics shared by the whole project: Chamfer distance (squared) and F-score.

All inputs are in the normalised object frame (bounding-box diagonal 1), so the F-score
thresholds 0.01 / 0.02 are 1% / 2% of the diagonal. Note that point-cloud-utils'
``chamfer_distance`` averages *unsquared* distances and is not this metric.

Empty predictions (a fit whose SDF has no zero crossing) score ``chamfer_distance = inf``
and ``fscore = 0``: a failed reconstruction is infinitely far, sorts last and stays
distinguishable from NaN, which the project reserves for "no ground truth available".
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
from scipy.spatial import cKDTree

CD_SAMPLES = 2048  # TouchSDF's setting
CD_SAMPLES_10K = 10000  # what TouchSDF's evaluation code is reported to use
CD_SAMPLES_30K = 30000  # DeepSDF's setting
#: sample count -> metric key suffix ("" for 2048, kept for the older CSVs' column names)
CD_SAMPLE_KEYS = {CD_SAMPLES: "", CD_SAMPLES_10K: "_10k", CD_SAMPLES_30K: "_30k"}


def _as_points(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.size == 0:
        return a.reshape(0, 3)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _as_mesh(vertices: np.ndarray, faces: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    v = _as_points(vertices, f"{name} vertices")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"{name} faces must have shape (F, 3), got {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"{name} faces index vertices outside 0..{len(v) - 1}")
    return v, f.astype(np.int64, copy=False)


def is_empty_mesh(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """True when the mesh has no face of positive area (nothing to sample)."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces).reshape(-1, 3)
    if len(v) == 0 or len(f) == 0:
        return True
    return bool(_face_areas(v, f.astype(np.int64)).sum() <= 0.0)


def _face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    tri = v[f]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """n points uniform by area on a triangle mesh, (n, 3) float64, deterministic by seed."""
    v, f = _as_mesh(vertices, faces, "mesh")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if len(f) == 0:
        raise ValueError("cannot sample an empty mesh (no faces)")
    areas = _face_areas(v, f)
    total = areas.sum()
    if not total > 0.0:
        raise ValueError("cannot sample a mesh whose faces all have zero area")
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(f), size=n, p=areas / total)
    r1 = np.sqrt(rng.random(n))  # sqrt makes the barycentric sample uniform over the triangle
    r2 = rng.random(n)
    tri = v[f[idx]]
    return (
        (1.0 - r1)[:, None] * tri[:, 0]
        + (r1 * (1.0 - r2))[:, None] * tri[:, 1]
        + (r1 * r2)[:, None] * tri[:, 2]
    )


def _nearest_sq(query: np.ndarray, ref: np.ndarray) -> np.ndarray:
    dist, _ = cKDTree(ref).query(query, k=1, workers=-1)
    return dist**2


def chamfer_distance(a: np.ndarray, b: np.ndarray) -> float:
    """mean_a min_b |a-b|^2 + mean_b min_a |a-b|^2 (squared distances); inf if either is empty."""
    a = _as_points(a, "a")
    b = _as_points(b, "b")
    if len(a) == 0 or len(b) == 0:
        return math.inf
    return float(_nearest_sq(a, b).mean() + _nearest_sq(b, a).mean())


def precision_recall(pred: np.ndarray, gt: np.ndarray, threshold: float) -> tuple[float, float]:
    """(fraction of pred within threshold of gt, fraction of gt within threshold of pred)."""
    if not threshold > 0:
        raise ValueError(f"threshold must be > 0, got {threshold}")
    pred = _as_points(pred, "pred")
    gt = _as_points(gt, "gt")
    if len(pred) == 0 or len(gt) == 0:
        return 0.0, 0.0
    t2 = threshold**2
    precision = float((_nearest_sq(pred, gt) <= t2).mean())
    recall = float((_nearest_sq(gt, pred) <= t2).mean())
    return precision, recall


def fscore(pred: np.ndarray, gt: np.ndarray, threshold: float) -> float:
    """Harmonic mean of precision and recall at ``threshold`` (0 when both are 0)."""
    precision, recall = precision_recall(pred, gt, threshold)
    if precision + recall == 0.0:
        return 0.0
    return 2.0 * precision * recall / (precision + recall)


def chamfer_floor(gt_vertices: np.ndarray, gt_faces: np.ndarray, n: int, seed: int = 0) -> float:
    """CD between two independent samplings of the same surface, n points each.

    What a perfect reconstruction would score at that sample count: with 2048 samples it is
    close to the values of good fits (a bowl: CD 0.0004 at 2048 samples, 0.00005 at 30000), so
    a CD means little without its floor beside it.
    """
    key = (hashlib.sha1(np.ascontiguousarray(gt_vertices, np.float64).tobytes()
                        + np.ascontiguousarray(gt_faces, np.int64).tobytes()).hexdigest(), n, seed)
    if key not in _FLOORS:
        ss = np.random.SeedSequence([seed, n, 0xF100]).spawn(2)
        a, b = (sample_surface(gt_vertices, gt_faces, n, int(s.generate_state(1)[0])) for s in ss)
        if len(_FLOORS) > 256:
            _FLOORS.clear()
        _FLOORS[key] = chamfer_distance(a, b)
    return _FLOORS[key]


_FLOORS: dict[tuple, float] = {}


def mesh_metrics(
    pred_vertices: np.ndarray,
    pred_faces: np.ndarray,
    gt_vertices: np.ndarray,
    gt_faces: np.ndarray,
    seed: int = 0,
) -> dict[str, float]:
    """CD at 2048, 10000 and 30000 samples, each with its floor, and F@1% / F@2% (30000).

    Both meshes must be in the normalised object frame. Empty prediction -> CD inf, F 0.
    Keys: chamfer_distance (2048), chamfer_distance_10k, chamfer_distance_30k, chamfer_floor,
    chamfer_floor_10k, chamfer_floor_30k, fscore_1pct, fscore_2pct.
    """
    gt_v, gt_f = _as_mesh(gt_vertices, gt_faces, "ground-truth")
    if is_empty_mesh(gt_v, gt_f):
        raise ValueError("ground-truth mesh is empty")
    floors = {f"chamfer_floor{suffix}": chamfer_floor(gt_v, gt_f, n, seed)
              for n, suffix in CD_SAMPLE_KEYS.items()}
    pred_v = np.asarray(pred_vertices, dtype=np.float64).reshape(-1, 3)
    pred_f = np.asarray(pred_faces).reshape(-1, 3)
    if is_empty_mesh(pred_v, pred_f):
        return {**{f"chamfer_distance{suffix}": math.inf for suffix in CD_SAMPLE_KEYS.values()},
                **floors, "fscore_1pct": 0.0, "fscore_2pct": 0.0}
    pred_v, pred_f = _as_mesh(pred_v, pred_f, "predicted")
    ss = np.random.SeedSequence(seed).spawn(4)
    seeds = [int(s.generate_state(1)[0]) for s in ss]
    p2k = sample_surface(pred_v, pred_f, CD_SAMPLES, seeds[0])
    g2k = sample_surface(gt_v, gt_f, CD_SAMPLES, seeds[1])
    p30k = sample_surface(pred_v, pred_f, CD_SAMPLES_30K, seeds[2])
    g30k = sample_surface(gt_v, gt_f, CD_SAMPLES_30K, seeds[3])
    # 10k: the first 10000 of the 30k samples (independent uniform draws, so a uniform sample)
    return {
        "chamfer_distance": chamfer_distance(p2k, g2k),
        "chamfer_distance_10k": chamfer_distance(p30k[:CD_SAMPLES_10K], g30k[:CD_SAMPLES_10K]),
        "chamfer_distance_30k": chamfer_distance(p30k, g30k),
        **floors,
        "fscore_1pct": fscore(p30k, g30k, 0.01),
        "fscore_2pct": fscore(p30k, g30k, 0.02),
    }
