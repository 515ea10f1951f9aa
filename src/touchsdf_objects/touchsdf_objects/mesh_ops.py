"""Triangle-mesh operations of the object library (numpy, trimesh, point-cloud-utils).

Checks, ShapeNet normalisation, watertightness and manifold tests, connected components,
watertight decimation and the atomic OBJ writer: everything objects.py needs to turn any mesh
into one watertight normalised surface, none of it about where the mesh came from.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)


def y_up_to_z_up() -> np.ndarray:
    """Rotation (3x3) from the object frame (+Y up, ShapeNet) to the simulator's (+Z up).

    A +90 degree turn about X: +Y -> +Z and +Z (ShapeNet's front) -> -Y. Its transpose goes back.
    """
    return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def rotation_matrix(axis: str, degrees: float) -> np.ndarray:
    """Right-handed rotation (3x3) by ``degrees`` about the normalised frame's x, y or z axis."""
    if axis not in ("x", "y", "z"):
        raise ValueError(f"rotation axis must be 'x', 'y' or 'z', got {axis!r}")
    if not np.isfinite(degrees):
        raise ValueError(f"rotation angle must be finite, got {degrees!r}")
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _check_vertices(vertices: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"vertices must be a non-empty (V,3) array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("vertices contain NaN or infinite values")
    return v


def _check_faces(faces: np.ndarray, num_vertices: int) -> np.ndarray:
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be an integer (F,3) array, got {f.dtype} {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= num_vertices):
        raise ValueError(f"face indices must lie in [0, {num_vertices}), got "
                         f"[{f.min()}, {f.max()}]")
    return f.astype(np.int64)


def normalise(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """ShapeNetCore v2 normalisation: bounding box centred at the origin with diagonal 1.

    Returns (normalised, centre, scale) with ``original = normalised * scale + centre``.
    """
    v = _check_vertices(vertices)
    lower, upper = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lower + upper)
    scale = float(np.linalg.norm(upper - lower))
    if scale <= 0.0:
        raise ValueError("cannot normalise: all vertices coincide (bounding box diagonal is 0)")
    return (v - centre) / scale, centre, scale


def is_watertight(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """True when the mesh is closed, edge-manifold and consistently oriented.

    That is: no face repeats a vertex, every undirected edge belongs to exactly two faces and every
    directed edge to exactly one (so neighbouring faces wind the same way).
    """
    f = _check_faces(faces, len(np.asarray(vertices)))
    if len(f) == 0:
        return False
    if np.any((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])):
        return False
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(f.max()) + 1
    keys = directed[:, 0] * n + directed[:, 1]
    if len(np.unique(keys)) != len(keys):  # a directed edge twice: flipped face or non-manifold
        return False
    reverse = np.sort(directed[:, 1] * n + directed[:, 0])
    return bool(np.array_equal(np.sort(keys), reverse))  # every edge has its opposite twin


def _is_closed_manifold(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Watertight and vertex-manifold (no two surface sheets meeting at a single vertex)."""
    import igl

    if not is_watertight(vertices, faces):
        return False
    return bool(np.all(igl.is_vertex_manifold(faces.astype(np.int64))))


def _euler_characteristic(faces: np.ndarray) -> int:
    """V - E + F of a closed mesh (E = 3F/2), using only referenced vertices."""
    return len(np.unique(faces)) - 3 * len(faces) // 2 + len(faces)


def count_components(faces: np.ndarray) -> int:
    """Number of edge-connected pieces of a triangle mesh."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, dtype=np.int64)
    n = int(f.max()) + 1 if f.size else 0
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    used = np.zeros(n, dtype=bool)
    used[f.ravel()] = True
    labels = connected_components(graph, directed=False)[1]
    return len(np.unique(labels[used]))


def _object_pieces(vertices: np.ndarray, faces: np.ndarray, min_share: float = 0.01,
                   touch_distance: float = 0.005
                   ) -> tuple[np.ndarray, np.ndarray, float, int, int] | None:
    """The largest piece and the pieces attached to it; None when there is one piece.

    Returns (vertices, faces, area share of the largest piece, pieces kept, pieces in all).
    A piece is part of the object when it holds at least ``min_share`` of the area and reaches
    into the largest piece or within ``touch_distance`` (a fraction of the bounding-box diagonal)
    of its surface: a mug handle modelled as a tube pushed into the cup's wall (pybullet_data's
    mug.obj). Everything else is debris: scans' floaters and the slivers that touch them at a
    vertex, which hold far under 1 % of the area. Pieces are joined by shared edges (faces
    meeting at a single vertex are separate pieces), as scans often touch their debris at a
    vertex.
    """
    import point_cloud_utils as pcu
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    face_label = trimesh.graph.connected_component_labels(mesh.face_adjacency,
                                                          node_count=len(faces))
    if len(np.unique(face_label)) < 2:
        return None
    area = np.asarray(mesh.area_faces)
    per_piece = np.bincount(face_label, weights=area) / max(area.sum(), 1e-300)
    best = int(np.argmax(per_piece))
    bv, bf = _compact(vertices, faces[face_label == best])
    closed = _is_closed_manifold(bv, bf)
    tolerance = touch_distance * float(np.linalg.norm(vertices.max(0) - vertices.min(0)))
    keep = face_label == best
    kept = 1
    for piece in np.flatnonzero(per_piece >= min_share):
        if piece == best:
            continue
        points = np.ascontiguousarray(vertices[np.unique(faces[face_label == piece])])
        distance = pcu.signed_distance_to_mesh(points, bv, bf.astype(np.int32))[0]
        # inside counts only when the largest piece is closed (else the sign means little)
        if np.abs(distance).min() <= tolerance or (closed and distance.min() < 0):
            keep |= face_label == piece
            kept += 1
    ov, of = _compact(vertices, faces[keep])
    return ov, of, float(per_piece[best]), kept, len(per_piece)


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop unreferenced vertices and renumber faces (keeps vertex order)."""
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return np.ascontiguousarray(vertices[used]), remap[faces]


def decimate_watertight(vertices: np.ndarray, faces: np.ndarray, max_faces: int,
                        method: str = "qslim") -> tuple[np.ndarray, np.ndarray]:
    """Edge-collapse a closed manifold mesh to at most ``max_faces`` faces, keeping it so.

    ``method``: "qslim" (libigl quadric error; on procedural meshes 2-4x smaller worst surface
    error than shortest-edge, at 3x its time) or "shortest_edge" (libigl midpoint collapse). The
    other method is the fallback; a result is accepted only when it is still closed, manifold and
    of the same Euler characteristic (no handle pinched shut).
    """
    import igl

    methods = {"qslim": igl.qslim, "shortest_edge": igl.decimate}
    if method not in methods:
        raise ValueError(f"decimation method must be one of {sorted(methods)}, got {method!r}")
    f = _check_faces(faces, len(vertices))
    if len(f) <= max_faces:
        return np.asarray(vertices, dtype=np.float64), f
    chi = _euler_characteristic(f)
    v64 = np.asarray(vertices, dtype=np.float64)
    order = [method] + [m for m in methods if m != method]
    for name in order:
        out_v, out_f, _, _ = methods[name](v64, f.astype(np.int32), int(max_faces))
        out_v, out_f = _compact(np.asarray(out_v), np.asarray(out_f, dtype=np.int64))
        if (len(out_f) <= max_faces and _is_closed_manifold(out_v, out_f)
                and _euler_characteristic(out_f) == chi):
            return out_v, out_f
        logger.debug("%s did not keep the mesh closed and manifold", name)
    raise ValueError(f"cannot decimate the mesh from {len(f)} to {max_faces} faces while keeping "
                     "it watertight; raise max_faces")


def save_obj(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a triangle mesh as a plain Wavefront OBJ (9 significant digits, 1-based faces),
    atomically (a reader never sees half a mesh)."""
    from touchsdf_common.files import atomic_write_text

    v = _check_vertices(vertices)
    f = _check_faces(faces, len(v))
    lines = ["# written by touchsdf_objects.objects.save_obj"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v.tolist()]
    lines += [f"f {a} {b} {c}" for a, b, c in (f + 1).tolist()]
    atomic_write_text(path, "\n".join(lines) + "\n")
