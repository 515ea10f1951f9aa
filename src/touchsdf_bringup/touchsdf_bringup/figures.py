"""Pictures people would rather look at than read: shape, touches and reconstruction side by side,
and Chamfer distance against the number of touches."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

#: View: ShapeNet's +Y is up, so plot (x, z, y) with y vertical.
_AXES = (0, 2, 1)


def _mesh_axes(ax, vertices: np.ndarray, faces: np.ndarray, color, title: str,
               max_faces: int = 20000) -> None:
    if len(faces) > max_faces:  # matplotlib draws every polygon: decimate, keep it quick
        import igl

        out = igl.qslim(np.asarray(vertices, np.float64), np.asarray(faces, np.int32), max_faces)
        vertices, faces = np.asarray(out[0]), np.asarray(out[1])
    tris = vertices[faces][:, :, _AXES]
    # simple Lambert shading from a fixed light so the shape reads without a renderer
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.4, -0.6, 0.7]) / np.linalg.norm([0.4, -0.6, 0.7])
    shade = 0.35 + 0.65 * np.clip(np.abs(n @ light), 0, 1)
    rgb = np.clip(np.outer(shade, matplotlib.colors.to_rgb(color)), 0, 1)
    ax.add_collection3d(Poly3DCollection(tris, facecolors=rgb, edgecolors="none"))
    _frame(ax, title)


def _frame(ax, title: str) -> None:
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(-0.5, 0.5)
    ax.set_zlim(-0.5, 0.5)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=20, azim=-60)
    ax.set_axis_off()
    ax.set_title(title, fontsize=11)


def _reconstruction_panels(fig, grid: tuple[int, int], first: int,
                           gt: tuple[np.ndarray, np.ndarray], patches: list[np.ndarray],
                           recon: tuple[np.ndarray, np.ndarray], cd: float | None,
                           max_faces: int = 20000, gt_title: str = "ground truth") -> None:
    """Ground truth | touch patches | reconstruction into subplots first..first+2 of ``grid``."""
    ax = fig.add_subplot(*grid, first, projection="3d")
    _mesh_axes(ax, *gt, "#9a9a9a", gt_title, max_faces)
    ax = fig.add_subplot(*grid, first + 1, projection="3d")
    colors = plt.cm.viridis(np.linspace(0, 1, max(1, len(patches))))
    for pts, c in zip(patches, colors, strict=False):
        p = pts[:, _AXES]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1.5, color=c, depthshade=False)
    _frame(ax, f"{len(patches)} touch patches")
    ax = fig.add_subplot(*grid, first + 2, projection="3d")
    label = "reconstruction" + (f" (CD {cd:.4f})" if cd is not None else "")
    if len(recon[1]):
        _mesh_axes(ax, *recon, "#3d7fc4", label, max_faces)
    else:
        _frame(ax, "reconstruction: empty mesh")


def reconstruction_figure(path: Path, gt: tuple[np.ndarray, np.ndarray],
                          patches: list[np.ndarray], recon: tuple[np.ndarray, np.ndarray],
                          title: str, cd: float | None) -> Path:
    """Ground truth | touch patches | reconstruction, all in the normalised object frame."""
    fig = plt.figure(figsize=(13, 4.6))
    _reconstruction_panels(fig, (1, 3), 1, gt, patches, recon, cd)
    fig.suptitle(title, fontsize=13)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@dataclass
class GalleryEntry:
    """One object of a gallery figure, everything in the normalised object frame."""

    name: str  # e.g. "mug:1003"
    gt: tuple[np.ndarray, np.ndarray]
    patches: list[np.ndarray]
    recon: tuple[np.ndarray, np.ndarray]
    cd: float | None


def gallery_figure(path: Path, entries: list[GalleryEntry], title: str, columns: int = 2,
                   max_faces: int = 3000, dpi: int = 80) -> Path:
    """Several objects (paper Figs. 5-6), ``columns`` side by side, each as ground truth |
    patches | reconstruction. Meshes are decimated to ``max_faces`` to keep the PNG small."""
    if not entries:
        raise ValueError("gallery_figure: no entries")
    rows = -(-len(entries) // columns)
    fig = plt.figure(figsize=(3.2 * 3 * columns, 3.4 * rows + 0.6))
    for k, e in enumerate(entries):
        r, c = divmod(k, columns)
        _reconstruction_panels(fig, (rows, 3 * columns), r * 3 * columns + 3 * c + 1, e.gt,
                               e.patches, e.recon, e.cd, max_faces, gt_title=e.name)
    fig.suptitle(title, fontsize=14)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def cd_curve_figure(path: Path, touches: list[int], cds: list[float], title: str,
                    reference: float | None = 0.005) -> Path:
    """Chamfer distance (2048 samples) against touches, log scale, with the paper's average."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(touches, cds, "o-", color="#3d7fc4", label="this run")
    if reference:
        ax.axhline(reference, color="#c44e3d", ls="--", lw=1,
                   label=f"TouchSDF paper, mean at 20 touches ({reference})")
    ax.set_yscale("log")
    ax.set_xlabel("touches")
    ax.set_ylabel("Chamfer distance (normalised, 2048 samples)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def aligned_set_figure(path: Path, objects: list[tuple[str, np.ndarray, np.ndarray]],
                       title: str, columns: int = 5, max_faces: int = 1500, dpi: int = 60
                       ) -> Path:
    """Each object in its canonical frame: a 3-D view above a top view (x right, z down the
    page, as seen from +Y) with the +X and +Z axes drawn, so a handle off +X or a lens off +Z
    shows at a glance."""
    if not objects:
        raise ValueError("aligned_set_figure: no objects")
    rows = -(-len(objects) // columns)
    fig = plt.figure(figsize=(2.6 * columns, 5.0 * rows + 0.5))
    for k, (name, vertices, faces) in enumerate(objects):
        r, c = divmod(k, columns)
        ax = fig.add_subplot(2 * rows, columns, 2 * r * columns + c + 1, projection="3d")
        _mesh_axes(ax, vertices, faces, "#9a9a9a", name, max_faces)
        ax = fig.add_subplot(2 * rows, columns, (2 * r + 1) * columns + c + 1)
        step = max(1, len(vertices) // 2500)
        order = np.argsort(vertices[::step, 1]) * step  # low points first, the rim on top
        ax.scatter(vertices[order, 0], vertices[order, 2], c=vertices[order, 1], s=0.3,
                   cmap="viridis")
        ax.annotate("", xy=(0.45, 0.0), xytext=(0.0, 0.0),
                    arrowprops={"arrowstyle": "->", "color": "#c44e3d"})
        ax.annotate("", xy=(0.0, 0.45), xytext=(0.0, 0.0),
                    arrowprops={"arrowstyle": "->", "color": "#3d7fc4"})
        ax.text(0.46, 0.0, "+x", color="#c44e3d", fontsize=8, va="center")
        ax.text(0.0, 0.47, "+z", color="#3d7fc4", fontsize=8, ha="center")
        ax.set_xlim(-0.55, 0.55)
        ax.set_ylim(0.55, -0.55)  # +z down the page: the view from above (+Y)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title, fontsize=13)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
