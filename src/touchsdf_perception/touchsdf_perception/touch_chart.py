"""Touch chart: the 25-vertex (5 x 5 grid) surface patch that the CNN predicts per touch.

The template is a flat square of side ``2 * chart_half_width_m`` in the sensor frame, lying in
the plane z = skin_radius_m (tangent to the undeformed skin tip, where contacts start), with
the grid triangulated into 2 * (G - 1)^2 = 32 triangles whose winding gives normals towards
-z (out of the object, towards the sensor). The CNN predicts vertex *offsets* from this
template (as in Smith et al. 2020): at initialisation the outputs are near zero, so the first
prediction is already a plausible contact patch, and the network only learns deformations.

Points are sampled uniformly by area (triangle chosen with probability proportional to its
area, uniform barycentric coordinates inside it); the sample positions are differentiable in
the vertex positions, which is what the Chamfer training loss needs.
"""

from __future__ import annotations

import numpy as np
import torch

from touchsdf_perception.cnn_config import TouchCNNConfig


def chart_faces(grid: int = 5) -> np.ndarray:
    """(2 (grid-1)^2, 3) int64 triangles of a grid x grid vertex chart, normals towards -z.

    Vertex index is row * grid + col, col along +x and row along +y of the sensor frame.
    """
    if grid < 2:
        raise ValueError(f"chart grid must be >= 2, got {grid}")
    faces = []
    for r in range(grid - 1):
        for c in range(grid - 1):
            a, b = r * grid + c, r * grid + c + 1
            d, e = (r + 1) * grid + c, (r + 1) * grid + c + 1
            # (a, d, b) and (b, d, e): (y step) x (x step) = -z
            faces.append((a, d, b))
            faces.append((b, d, e))
    return np.asarray(faces, dtype=np.int64)


def template_vertices(config: TouchCNNConfig) -> np.ndarray:
    """(grid^2, 3) float32 flat template at the skin tip, sensor frame, metres."""
    g = config.chart_grid
    s = np.linspace(-config.chart_half_width_m, config.chart_half_width_m, g)
    y, x = np.meshgrid(s, s, indexing="ij")
    z = np.full_like(x, config.skin_radius_m)
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(np.float32)


def face_normals(vertices: torch.Tensor, faces: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit normals oriented towards -z of the sensor, and areas (m^2), per triangle.

    vertices (B, V, 3), faces (F, 3) -> normals (B, F, 3), areas (B, F). A predicted chart can
    fold; each triangle's normal is flipped to face the sensor (n_z <= 0) so that normals always
    point out of the touched object.
    """
    v0, v1, v2 = (vertices[:, faces[:, k]] for k in range(3))
    cross = torch.linalg.cross(v1 - v0, v2 - v0, dim=-1)
    norm = cross.norm(dim=-1)
    areas = 0.5 * norm
    normals = cross / norm.clamp_min(1e-20).unsqueeze(-1)
    flip = torch.where(normals[..., 2:3] > 0, -1.0, 1.0).to(normals.dtype)
    return normals * flip, areas


def sample_chart(
    vertices: torch.Tensor,
    faces: torch.Tensor,
    num_samples: int,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample points uniformly by area on each chart (differentiable in the vertices).

    vertices (B, V, 3) metres, faces (F, 3) -> points (B, N, 3), normals (B, N, 3) (the normal
    of the triangle each point lies on, oriented towards the sensor).
    """
    if vertices.ndim != 3 or vertices.shape[-1] != 3:
        raise ValueError(f"vertices must be (B, V, 3), got {tuple(vertices.shape)}")
    if num_samples < 1:
        raise ValueError(f"num_samples must be >= 1, got {num_samples}")
    normals, areas = face_normals(vertices, faces)
    weights = areas.detach().float() + 1e-30  # degenerate chart: fall back to uniform
    tri = torch.multinomial(weights, num_samples, replacement=True, generator=generator)
    u = torch.rand(vertices.shape[0], num_samples, 1, generator=generator, dtype=vertices.dtype)
    v = torch.rand(vertices.shape[0], num_samples, 1, generator=generator, dtype=vertices.dtype)
    su = u.sqrt()  # uniform in a triangle: (1 - sqrt u) v0 + sqrt u (1 - v) v1 + sqrt u v v2
    tri_v = faces[tri]  # (B, N, 3) vertex indices
    batch = torch.arange(vertices.shape[0]).unsqueeze(1)
    p0 = vertices[batch, tri_v[..., 0]]
    p1 = vertices[batch, tri_v[..., 1]]
    p2 = vertices[batch, tri_v[..., 2]]
    points = (1.0 - su) * p0 + su * (1.0 - v) * p1 + su * v * p2
    point_normals = normals[batch, tri]
    return points, point_normals
