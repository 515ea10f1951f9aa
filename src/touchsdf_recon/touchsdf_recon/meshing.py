"""Marching cubes on a decoder's SDF, evaluating the network only where the surface can be.

Coarse-to-fine: evaluate the SDF on a coarse grid (e.g. 32 cells per axis); a cell can hold
surface only if its corners change sign or the smallest |sdf| among them is below
``margin`` x its diagonal (an SDF is 1-Lipschitz, so farther than one diagonal from every
corner means no zero inside). Those cells are split in 2 x 2 x 2 and the test repeated on
the finer grid until the final resolution (256 cells per axis by default). Grid points that
were never evaluated take the value of the nearest evaluated coarser point; that value has
the right sign and magnitude >= margin x coarse diagonal, so marching cubes finds no
surface there (the brief's "sign * large", keeping the magnitude we know). ``dense`` mode
evaluates every grid point and serves as the reference.

Vertices are returned in the SDF's (normalised object) frame; :func:`transform_vertices`
maps them to the world. Faces are wound outwards (counter-clockwise seen from outside).
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from touchsdf_common.files import atomic_write_bytes

from touchsdf_recon.precision import Bf16Setting, check_bf16, decoder_autocast, use_bf16

log = logging.getLogger(__name__)

SdfFunction = Callable[[np.ndarray], np.ndarray]  # (N, 3) float32 points -> (N,) sdf


@dataclass(frozen=True)
class MeshingConfig:
    """Marching-cubes grid and coarse-to-fine schedule (box in normalised frame units)."""

    resolution: int = 256  # cells per axis of the final grid (resolution + 1 points)
    coarse_resolution: int = 32  # cells per axis of the first grid; resolution / it = 2^k
    box_min: float = -1.0  # the grid spans [box_min, box_max]^3
    box_max: float = 1.0
    margin: float = 1.5  # refine a cell if min |sdf| at its corners < margin * cell diagonal
    mode: str = "coarse_to_fine"  # or "dense" (evaluate every grid point, the reference)
    batch_points: int = 16384  # decoder batch size (16k is the fastest on 2 CPU cores)
    bf16: Bf16Setting = "auto"  # bfloat16 autocast of the decoder: true, false or auto (where
    # the CPU has bf16 matrix units; precision.py)
    keep_largest_component: bool = False  # drop floating blobs (all six categories are one part)
    # ... but keep the pieces within attached_gap of the largest (normalised units; 0.01 = 2 mm
    # at 0.2 m, about a cell of the 256^3 grid): marching cubes cuts a thin handle off at its
    # neck (mug:1002: 0.0004 from the body, CD30k 0.0003 with it, 0.0017 without)
    attached_gap: float = 0.01

    def __post_init__(self) -> None:
        if self.mode not in ("coarse_to_fine", "dense"):
            raise ValueError(f"mode must be 'coarse_to_fine' or 'dense', got {self.mode!r}")
        if self.resolution < 2 or self.coarse_resolution < 2:
            raise ValueError("resolution and coarse_resolution must be >= 2")
        ratio = self.resolution / self.coarse_resolution
        if self.mode == "coarse_to_fine" and (
            ratio < 1 or ratio != int(ratio) or int(ratio) & (int(ratio) - 1)
        ):
            raise ValueError(
                f"resolution/coarse_resolution must be a power of two, got "
                f"{self.resolution}/{self.coarse_resolution}"
            )
        if not self.box_max > self.box_min:
            raise ValueError(f"box_max {self.box_max} must exceed box_min {self.box_min}")
        if self.margin < 1.0:
            raise ValueError(f"margin must be >= 1 (Lipschitz bound), got {self.margin}")
        if self.batch_points < 1:
            raise ValueError("batch_points must be >= 1")
        if not self.attached_gap >= 0:
            raise ValueError(f"attached_gap must be >= 0, got {self.attached_gap}")
        check_bf16(self.bf16, "meshing bf16")


@dataclass(frozen=True)
class MeshResult:
    """Triangle mesh in the SDF's frame; empty (0 vertices) when the SDF has no zero crossing."""

    vertices: np.ndarray  # (V, 3) float64, normalised object frame
    faces: np.ndarray  # (F, 3) int64, outward winding
    num_evaluations: int  # decoder evaluations spent
    time_s: float
    message: str = ""  # why the mesh is empty, if it is

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


def decoder_sdf(
    decoder: torch.nn.Module, latent: torch.Tensor, batch_points: int = 16384,
    bf16: Bf16Setting = "auto",
) -> SdfFunction:
    """Wrap a (frozen) decoder and one latent code as a numpy SDF function."""
    latent = latent.detach().float().reshape(-1)
    bf16 = use_bf16(bf16)  # resolved once, not per call

    def fn(points: np.ndarray) -> np.ndarray:
        out = np.empty(len(points), dtype=np.float32)
        with torch.inference_mode(), decoder_autocast(bf16):
            for start in range(0, len(points), batch_points):
                chunk = torch.from_numpy(np.ascontiguousarray(points[start : start + batch_points]))
                out[start : start + len(chunk)] = decoder(chunk, latent).float().numpy()
        return out

    return fn


def _grid_points(idx: np.ndarray, n_cells: int, lo: float, hi: float) -> np.ndarray:
    """Integer grid indices (M, 3) -> float32 coordinates."""
    return (lo + idx.astype(np.float64) * ((hi - lo) / n_cells)).astype(np.float32)


def _corner_reduce(a: np.ndarray, op: np.ufunc) -> np.ndarray:
    """op over the 8 corners of every cell, separably: (n+1)^3 points -> n^3 cells."""
    a = op(a[:-1], a[1:])
    a = op(a[:, :-1], a[:, 1:])
    return op(a[:, :, :-1], a[:, :, 1:])


def _cells_to_refine(values: np.ndarray, active: np.ndarray, thr: float) -> np.ndarray:
    """Active cells whose corners change sign or come within ``thr`` of the surface."""
    near = _corner_reduce(np.abs(values), np.minimum) < thr
    neg = values < 0
    crossing = _corner_reduce(neg, np.logical_or) & ~_corner_reduce(neg, np.logical_and)
    return (near | crossing) & active


def _corner_mask(cells: np.ndarray) -> np.ndarray:
    """Grid points that are a corner of at least one marked cell: n^3 cells -> (n+1)^3 points."""
    for axis in range(3):
        shape = list(cells.shape)
        shape[axis] += 1
        pts = np.zeros(shape, dtype=bool)
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis] = slice(0, -1)
        hi[axis] = slice(1, None)
        pts[tuple(lo)] |= cells
        pts[tuple(hi)] |= cells
        cells = pts
    return cells


def _upsample_nearest(values: np.ndarray) -> np.ndarray:
    """(m+1)^3 grid -> (2m+1)^3 grid; fine point i takes coarse point i // 2 (per axis)."""
    for axis in range(3):
        values = np.repeat(values, 2, axis=axis)
    return values[:-1, :-1, :-1]


def _bbox(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive index bounds of the True entries of a non-empty 3-D mask."""
    lo, hi = [], []
    for axis in range(3):
        hit = np.flatnonzero(mask.any(axis=tuple(a for a in range(3) if a != axis)))
        lo.append(hit[0])
        hi.append(hit[-1])
    return np.array(lo), np.array(hi)


@dataclass(frozen=True)
class SdfGrid:
    """SDF values on the sub-grid of the final grid that can hold the surface."""

    values: np.ndarray  # (a+1, b+1, c+1) float32
    offset: np.ndarray  # (3,) index of values[0, 0, 0] in the final (resolution+1)^3 grid
    num_evaluations: int


def sdf_grid(sdf: SdfFunction, config: MeshingConfig) -> SdfGrid:
    """SDF on the final grid, dense or coarse-to-fine (cropped to where the surface can be).

    Coarse-to-fine keeps, at every level, only the bounding box of the cells still to refine,
    so the bookkeeping arrays shrink with the object instead of spanning the whole box.
    """
    lo, hi = config.box_min, config.box_max

    def evaluate(idx: np.ndarray, n_cells: int) -> np.ndarray:
        out = np.asarray(sdf(_grid_points(idx, n_cells, lo, hi)), dtype=np.float32)
        if out.shape != (len(idx),):
            raise ValueError(f"the SDF returned shape {out.shape} for {len(idx)} points")
        if not np.all(np.isfinite(out)):
            raise ValueError("the SDF returned NaN or inf values")
        return out

    if config.mode == "dense":
        n = config.resolution
        axis = np.arange(n + 1)
        values = np.empty((n + 1) ** 3, dtype=np.float32)
        slab = (n + 1) ** 2
        jj, kk = np.meshgrid(axis, axis, indexing="ij")
        for i in range(n + 1):  # one x-slab at a time keeps memory at (n+1)^2 x 3 floats
            idx = np.stack([np.full(slab, i), jj.ravel(), kk.ravel()], axis=1)
            values[i * slab : (i + 1) * slab] = evaluate(idx, n)
        return SdfGrid(values.reshape(n + 1, n + 1, n + 1), np.zeros(3, np.int64), (n + 1) ** 3)

    n = config.coarse_resolution
    idx = np.stack(np.meshgrid(*([np.arange(n + 1)] * 3), indexing="ij"), axis=-1).reshape(-1, 3)
    values = evaluate(idx, n).reshape(n + 1, n + 1, n + 1)
    evaluations = len(idx)
    offset = np.zeros(3, np.int64)  # grid index of values[0, 0, 0] at the current level
    active = np.ones((n, n, n), dtype=bool)
    while n < config.resolution:
        diag = math.sqrt(3.0) * (hi - lo) / n
        refine = _cells_to_refine(values, active, config.margin * diag)
        if not refine.any():
            break  # nothing near zero: no surface (extract_mesh reports an empty mesh)
        c_lo, c_hi = _bbox(refine)
        refine = refine[c_lo[0] : c_hi[0] + 1, c_lo[1] : c_hi[1] + 1, c_lo[2] : c_hi[2] + 1]
        values = values[c_lo[0] : c_hi[0] + 2, c_lo[1] : c_hi[1] + 2, c_lo[2] : c_hi[2] + 2]
        offset = 2 * (offset + c_lo)
        n *= 2
        active = refine
        for axis in range(3):
            active = np.repeat(active, 2, axis=axis)
        values = _upsample_nearest(values)
        needed = _corner_mask(active)
        needed[::2, ::2, ::2] = False  # offset is even: these coincide with known coarse points
        new_idx = np.argwhere(needed)
        if len(new_idx):
            values[needed] = evaluate(new_idx + offset, n)
        evaluations += len(new_idx)
    if n < config.resolution:  # stopped early: no sign change anywhere, keep only the sign
        values = np.full((2, 2, 2), 1.0 if values.min() >= 0 else -1.0, dtype=np.float32)
        offset = np.zeros(3, np.int64)
    return SdfGrid(values, offset, evaluations)


def _marching_cubes(grid: SdfGrid, config: MeshingConfig) -> tuple[np.ndarray, np.ndarray]:
    """skimage marching cubes at level 0 over the sub-box holding sign changes."""
    from skimage.measure import marching_cubes

    values = grid.values
    neg = values < 0
    if neg.all() or not neg.any():
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    # crop to the bounding box of points next to a sign change, to skip empty space
    change = np.zeros_like(neg)
    for axis in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[axis] = slice(0, -1)
        b[axis] = slice(1, None)
        diff = neg[tuple(a)] != neg[tuple(b)]
        change[tuple(a)] |= diff
        change[tuple(b)] |= diff
    if not change.any():
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    start, stop = _bbox(change)
    stop = stop + 1
    sub = values[start[0] : stop[0], start[1] : stop[1], start[2] : stop[2]]
    if min(sub.shape) < 2:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    step = (config.box_max - config.box_min) / config.resolution
    verts, faces, _, _ = marching_cubes(sub, level=0.0, spacing=(step, step, step))
    verts = verts.astype(np.float64) + config.box_min + (start + grid.offset) * step
    # With gradient_direction="descent" (default) skimage winds faces counter-clockwise seen
    # from the side of larger values: outwards for an SDF negative inside (checked by the
    # positive signed volume in tests/test_meshing.py).
    faces = faces.astype(np.int64)
    return verts, faces


def largest_component(vertices: np.ndarray, faces: np.ndarray, attached_gap: float = 0.0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The connected part (faces sharing vertices) with the most faces, with every other part
    that comes within ``attached_gap`` of it (vertex to vertex, the mesh's units), vertices
    re-indexed: a floating blob goes, a handle cut off at a neck thinner than a cell stays."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(vertices)
    rows = np.repeat(np.arange(len(faces)), 3)
    incidence = coo_matrix((np.ones(len(rows)), (rows, faces.ravel())), shape=(len(faces), n))
    # vertex graph: vertices linked through faces; components of vertices = of faces
    adj = (incidence.T @ incidence).tocsr()
    _, labels = connected_components(adj, directed=False)
    face_label = labels[faces[:, 0]]
    keep_label = np.bincount(face_label).argmax()
    keep = face_label == keep_label
    if attached_gap > 0:
        body = cKDTree(vertices[labels == keep_label])
        gap, _ = body.query(vertices, distance_upper_bound=attached_gap)
        near = np.unique(labels[np.isfinite(gap)])  # every part with a vertex that close
        keep = np.isin(face_label, near)
    kept = faces[keep]
    used = np.unique(kept)
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[kept]


def extract_mesh(sdf: SdfFunction, config: MeshingConfig | None = None) -> MeshResult:
    """Mesh the zero level set of ``sdf`` over the config's box; empty mesh if none."""
    config = config or MeshingConfig()
    t0 = time.perf_counter()
    grid = sdf_grid(sdf, config)
    values, evaluations = grid.values, grid.num_evaluations
    verts, faces = _marching_cubes(grid, config)
    if config.keep_largest_component and len(faces):
        verts, faces = largest_component(verts, faces, config.attached_gap)
    message = ""
    if len(faces) == 0:
        message = (
            "SDF has no zero crossing in the box: it is "
            + ("negative" if values.max() < 0 else "positive")
            + " everywhere sampled; empty mesh"
        )
        log.warning(message)
    return MeshResult(verts, faces, evaluations, time.perf_counter() - t0, message)


def mesh_decoder(
    decoder: torch.nn.Module, latent: torch.Tensor, config: MeshingConfig | None = None
) -> MeshResult:
    """Mesh a frozen decoder at one latent code (see :func:`extract_mesh`)."""
    config = config or MeshingConfig()
    return extract_mesh(decoder_sdf(decoder, latent, config.batch_points, config.bf16), config)


def transform_vertices(vertices: np.ndarray, pose_4x4: np.ndarray, scale: float) -> np.ndarray:
    """World coordinates of normalised-frame vertices: world = pose * (scale * v), metres."""
    v = np.asarray(vertices, dtype=np.float64)
    pose = np.asarray(pose_4x4, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (N, 3), got {v.shape}")
    if pose.shape != (4, 4):
        raise ValueError(f"pose must be a 4x4 matrix, got shape {pose.shape}")
    if not np.allclose(pose[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError("pose's last row must be [0, 0, 0, 1]")
    if not scale > 0:
        raise ValueError(f"scale must be > 0, got {scale}")
    return (scale * v) @ pose[:3, :3].T + pose[:3, 3]


def normalised_vertices(points: np.ndarray, pose_4x4: np.ndarray, scale: float) -> np.ndarray:
    """The inverse of :func:`transform_vertices`: world points (m) in the normalised frame."""
    pose = np.asarray(pose_4x4, dtype=np.float64)
    if not scale > 0:
        raise ValueError(f"scale must be > 0, got {scale}")
    return (np.asarray(points, dtype=np.float64) - pose[:3, 3]) @ pose[:3, :3] / scale


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"faces index vertices outside 0..{len(v) - 1}")
    return v, f


def write_obj(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """ASCII Wavefront OBJ (1-based indices), written atomically."""
    v, f = _check_mesh(vertices, faces)
    lines = ["# touchsdf_recon mesh"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())


def write_ply(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Binary little-endian PLY (float32 xyz, uchar-count int32 faces), written atomically."""
    v, f = _check_mesh(vertices, faces)
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment touchsdf_recon mesh\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    face_rec = np.zeros(len(f), dtype=np.dtype([("n", "u1"), ("idx", "<i4", (3,))]))
    face_rec["n"] = 3
    face_rec["idx"] = f
    body = v.astype("<f4").tobytes() + face_rec.tobytes()
    atomic_write_bytes(path, header + body)


def write_mesh(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """OBJ or PLY by file extension."""
    ext = os.path.splitext(str(path))[1].lower()
    if ext == ".obj":
        write_obj(path, vertices, faces)
    elif ext == ".ply":
        write_ply(path, vertices, faces)
    else:
        raise ValueError(f"unsupported mesh format {ext!r} (use .obj or .ply)")

