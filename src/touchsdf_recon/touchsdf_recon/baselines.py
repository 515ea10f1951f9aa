"""Baselines on the same touches, so the DeepSDF prior is measured, not assumed.

- points: the accumulated patch points themselves (what touching alone gives);
- convex_hull: a closed surface fitted without any learned prior;
- nearest_training_shape: the training shape whose latent code is nearest to the fitted one
  (what a retrieval method would return).
All in the normalised object frame, scored with the same metrics as the reconstruction.
"""

from __future__ import annotations

import numpy as np

from touchsdf_recon.metrics import CD_SAMPLES, chamfer_distance, fscore, mesh_metrics, sample_surface


def points_metrics(points: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray,
                   seed: int = 0) -> dict[str, float]:
    """CD and F-score of the raw touch points (subsampled to 2048 like a mesh sample)."""
    rng = np.random.default_rng(seed)
    pts = np.asarray(points, dtype=np.float64)
    sub = pts[rng.choice(len(pts), min(CD_SAMPLES, len(pts)), replace=False)]
    gt = sample_surface(gt_vertices, gt_faces, CD_SAMPLES, seed)
    gt30 = sample_surface(gt_vertices, gt_faces, 30000, seed + 1)
    return {"chamfer_distance": chamfer_distance(sub, gt),
            "fscore_1pct": fscore(pts, gt30, 0.01)}


def convex_hull_metrics(points: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray,
                        seed: int = 0) -> dict[str, float]:
    """Metrics of the convex hull of the touch points (inf when they span no volume)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(np.asarray(points, dtype=np.float64))
    except (QhullError, ValueError):
        return {"chamfer_distance": float("inf"), "fscore_1pct": 0.0}
    m = mesh_metrics(hull.points, hull.simplices, gt_vertices, gt_faces, seed)
    return {"chamfer_distance": m["chamfer_distance"], "fscore_1pct": m["fscore_1pct"]}


def nearest_training_shape(latent, training_latents, training_ids: list[str]) -> tuple[int, str]:
    """Index and id of the training latent code nearest (L2) to latent."""
    d = ((training_latents - latent.reshape(1, -1)) ** 2).sum(dim=1)
    k = int(d.argmin())
    return k, training_ids[k]


def nearest_shape_metrics(recon, gt_vertices: np.ndarray, gt_faces: np.ndarray,
                          seed: int = 0) -> dict[str, float | str]:
    """Metrics of the training shape nearest in latent space, meshed at the live resolution."""
    from touchsdf_recon.meshing import mesh_decoder

    k, object_id = nearest_training_shape(recon.latent, recon.training_latents,
                                          recon.training_object_ids)
    mesh = mesh_decoder(recon.decoder, recon.training_latents[k], recon.config.live_meshing)
    m = mesh_metrics(mesh.vertices, mesh.faces, gt_vertices, gt_faces, seed)
    return {"chamfer_distance": m["chamfer_distance"], "fscore_1pct": m["fscore_1pct"],
            "nearest": object_id}
