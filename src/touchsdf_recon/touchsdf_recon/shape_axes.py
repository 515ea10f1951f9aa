"""Where each training shape's body axis stands relative to its bounding-box centre.

The touched walls place the axis of a round body to a millimetre (placement.touch_axis_centre),
but the placement the fit needs is the bounding-box centre, and the two differ by a fact of the
shape: 0 for a bottle, 13-22 mm (at 0.2 m) for a mug whose handle widens its box, 11-19 mm for
a camera. Each training code's own offset (the same circle fit, on its whole decoded surface)
lets a start at any yaw stand where its shape's axis meets the touched one.

Meshing 166 codes takes about 2.5 minutes on one core, so the offsets are cached on disk
($TOUCHSDF_CACHE/code_axes/, keyed by the decoder's and the codes' bytes). Units: normalised
object frame (+Y up, ShapeNet's convention). rclpy-free.
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

import numpy as np
import torch

from touchsdf_recon.meshing import MeshingConfig, mesh_decoder
from touchsdf_recon.placement import touch_axis_centre

log = logging.getLogger(__name__)

OBJECT_UP = np.array([0.0, 1.0, 0.0])  # the normalised object frame's up (ShapeNet, +Y)
CACHE_FORMAT = "code_axes/2"  # bump when the axis computation changes


def shape_axis(vertices: np.ndarray, faces: np.ndarray, samples: int = 4000,
               seed: int = 0) -> np.ndarray:
    """The body axis (a horizontal vector in the mesh's frame, +Y up) of one mesh: the circle
    fit of touch_axis_centre on ``samples`` area-weighted surface points with their face
    normals; the origin where the mesh has no side-facing surface."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    if not len(mesh.faces) or mesh.area <= 0:
        return np.zeros(3)
    points, face = trimesh.sample.sample_surface(mesh, samples, seed=seed)
    centre = touch_axis_centre(points, mesh.face_normals[face], OBJECT_UP, min_arc_deg=0.0)
    return np.zeros(3) if centre is None else centre


def code_axes(decoder: torch.nn.Module, codes: torch.Tensor, resolution: int = 64,
              progress: bool = False) -> np.ndarray:
    """(C, 3) each code's body axis in the object frame (shape_axis of its decoded mesh,
    marching cubes at ``resolution`` cells, 3 mm at 0.2 m with 64)."""
    config = MeshingConfig(resolution=resolution, coarse_resolution=min(16, resolution),
                           bf16=False)
    rows = range(len(codes))
    if progress:
        from tqdm import tqdm

        rows = tqdm(rows, desc="training shapes' axes", unit="code")
    out = np.zeros((len(codes), 3))
    for i in rows:
        mesh = mesh_decoder(decoder, codes[i], config)
        out[i] = shape_axis(mesh.vertices, mesh.faces)
    return out


def _digest(decoder: torch.nn.Module, codes: torch.Tensor, resolution: int) -> str:
    h = hashlib.sha256(f"{CACHE_FORMAT}:{resolution}".encode())
    for tensor in (*decoder.state_dict().values(), codes):
        h.update(tensor.detach().float().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def cached_code_axes(decoder: torch.nn.Module, codes: torch.Tensor, resolution: int = 64,
                     cache_dir: str | os.PathLike | None = None) -> np.ndarray:
    """code_axes, read from (or written to) the cache: computed once per model."""
    if cache_dir is None:
        from touchsdf_common.cache import cache_root

        cache_dir = cache_root() / "code_axes"
    path = Path(cache_dir) / f"{_digest(decoder, codes, resolution)}.npy"
    if path.is_file():
        axes = np.load(path)
        if axes.shape == (len(codes), 3):
            return axes
        log.warning("code axes cache %s has shape %s, not (%d, 3): recomputing", path,
                    axes.shape, len(codes))
    log.info("computing the %d training shapes' axes (once per model, cached in %s)",
             len(codes), path.parent)
    axes = code_axes(decoder, codes, resolution, progress=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npy")
    np.save(tmp, axes)
    os.replace(tmp, path)  # atomic: parallel workers never read a half-written file
    return axes
