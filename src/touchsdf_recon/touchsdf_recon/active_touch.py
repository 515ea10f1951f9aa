"""Active touch (issue #14): where is the fitted shape least certain, and which touch tells most.

Uncertainty comes from the prior itself, by a linearised Laplace approximation over the latent
code. The training codes give a Gaussian prior over shapes, N(mean, covariance of the codes);
each fit sample adds an observation of the SDF there with noise ``noise_std``; linearising the
decoder about the fitted code z*, the posterior covariance of the code is

    Sigma = (Sigma0^-1 + J^T J / noise^2)^-1,    J_i = d sdf(x_i, z) / dz at z*

and the standard deviation of the surface position at a surface point c (along its normal) is
sqrt(J_c Sigma J_c^T) / |grad_x sdf(c)|. Touched regions come out certain, the rest of the
surface as uncertain as the training set varies there (a mug's handle, a bottle's neck).

A touch observes a patch, not a point. The candidate touches are points on the predicted surface
(random points in the box projected onto the zero level set); each one's score is the expected
information of observing its patch (a disc of ``patch_radius_m`` in its tangent plane),
0.5 logdet(I + G Sigma G^T / noise^2) nats, so a patch of points that all say the same thing
counts once; or (``objective: surface_variance``, not shipped) the variance of the surface
position it is expected to remove, averaged over the whole predicted surface
(surface_variance_removed), so that a code direction counts by how much surface it moves; or
(``objective: uniform``, a control) none: the same candidates in a random order.
Reachability is the robot's to judge; here only what any arm on a table needs: above the
table, not approached from below, not on a touched patch, and a press that fits the predicted
shape (approachable()).

Everything is in the normalised frame of the fitted shape except the ``_m`` fields (metres),
which the caller converts with the placement's scale. No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree
from touchsdf_common.tactip import TacTipGeometry

# ActiveTouchConfig.objective -> the unit of its scores
# "uniform": a random order of the same candidates, its scores the random keys (a control: what
# the scoring adds over touching the predicted surface blindly)
OBJECTIVE_UNITS = {"information": "nats", "surface_variance": "mm^2", "uniform": "random key"}


@dataclass(frozen=True)
class ActiveTouchConfig:
    """How candidate touches are proposed and scored (recon.yaml ``active_touch:``)."""

    candidates: int = 768  # surface points scored per decision
    proposal_points: int = 6000  # random box points projected onto the predicted surface
    # half the side of that box (normalised units): the decoder's shapes have a bounding-box
    # diagonal of 1, so they lie within +-0.5; of [-1, 1]^3 only about 2 % is near a surface
    # (1.0 before session 31: a pool of 2-30 candidates; 0.6 puts about 5x more on it)
    proposal_half_width: float = 0.6
    projection_steps: int = 3  # Newton steps x <- x - sdf grad / |grad|^2
    near_surface: float = 0.1  # proposals with |sdf| above this are dropped before projecting
    on_surface: float = 0.01  # ... and after projecting (normalised units)
    data_points: int = 768  # fit samples (surface points) that enter the posterior
    noise_std_m: float = 0.001  # std of one observed SDF value (the patch error, ~1 mm)
    prior_shrinkage: float = 0.05  # prior covariance shrunk towards its mean variance
    patch_radius_m: float = 0.006  # a touch observes the surface this far around its centre
    patch_points: int = 8  # points of the patch in the information estimate (centre + ring)
    max_patch_deviation_m: float = 0.002  # surface farther from the patch disc: an edge, skip
    suggestion_spacing_m: float = 0.015  # suggestions at least this far apart
    # The press must fit the predicted shape (approachable()): the sensor centre, from contact
    # to the body's end (the sensor geometry: touchsdf_common's tactip.yaml), keeps
    # approach_clearance x the skin radius from the surface (the decoder's SDF saturates at the
    # fit's clamp, 0.1 = 20 mm at 0.2 m), and the patch is held up.
    approach_samples: int = 8
    approach_clearance: float = 0.8
    # from every touched point (metres): 2.5 cm since session 23 (1 cm before): touches kept
    # apart see more of the shape, where the posterior may be confident and wrong (results.md,
    # "Active touch": F@1% and CD30k better on both object sets)
    min_separation_m: float = 0.025
    min_height_m: float = 0.02  # above the table (metres): the sensor radius, lower side
    # touches would put the sensor into the table (and a cup's floor, 1-2 cm up, is refused)
    # The sensor pressing the candidate along its normal (sensor_config's skin and body, its tip
    # on the point) keeps its lowest point this far above the table (metres; the simulator's
    # touch.table_clearance_m): the geometry min_height_m stands in for, which lets a cup's
    # floor or another low up-facing surface be pressed from above (results.md, "Active touch",
    # session 32). None: not checked (as shipped)
    table_clearance_m: float | None = None
    min_normal_z: float = -0.2  # outward normal's world z at least this (no touch from below)
    # candidates whose outward normal's world z is at least this are pressed from above and need
    # not be held up by the predicted shape (approachable): the guided approach starts 4 cm out
    # and stops at the first contact, so it finds a lid the fit has lowered or rounded, which the
    # held-up test refuses (results.md, "Active touch", session 31). None: every candidate is
    # tested (as shipped)
    top_normal_z: float | None = None
    # ... and only within this horizontal distance (metres) of the placement's vertical axis
    # (None: anywhere on the top): a lid lies about the axis, a wide fitted top may overhang it
    top_radius_m: float | None = None
    # Candidates in free space as well (free_space_proposals): points outside the predicted
    # shape where the surface may be all the same (its SDF within free_space_z posterior stds
    # of zero: a handle the fit has not found), this many per decision beside the surface ones
    # (0: surface candidates only). The press aims at the point and goes on to the predicted
    # surface behind it if nothing is there.
    free_space_candidates: int = 0
    free_space_z: float = 2.0
    # The cold start's other fits as a committee (committee_information): a candidate where
    # their surfaces lie far from the current one tells the basins apart, which the local
    # posterior above cannot see (it knows one basin). Its expected log-likelihood ratio (nats)
    # is added to the information times committee_weight (0: off); members whose loss on the
    # current samples exceeds committee_loss_ratio x the current fit's are left out.
    committee_weight: float = 0.0
    committee_loss_ratio: float = 2.0
    committee_points: int = 4096  # fit samples that score the members' losses (forward only)
    # What a touch is worth (rank_touches): "information", the expected information of its
    # patch about the code (nats; D-optimal: every uncertain direction of the code alike), or
    # "surface_variance", the expected fall of the surface's variance averaged over the whole
    # predicted surface (mm^2; V-optimal: a code direction counts by how much surface it moves,
    # which is what the F-score and the CD measure), over variance_points surface samples; or
    # "uniform", the same candidates in a random order (a control, not an objective: it tells
    # what the scoring adds over a blind choice; the simulator's random touches instead sample
    # the true surface, which no real robot knows)
    objective: str = "information"
    variance_points: int = 1024
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("candidates", "proposal_points", "data_points", "patch_points",
                     "approach_samples"):
            if getattr(self, name) < 1:
                raise ValueError(f"active_touch.{name} must be >= 1, got {getattr(self, name)}")
        if self.patch_points < 2:
            raise ValueError("active_touch.patch_points must be >= 2 (a centre and a ring)")
        for name in ("near_surface", "on_surface", "noise_std_m", "patch_radius_m",
                     "max_patch_deviation_m", "suggestion_spacing_m", "approach_clearance",
                     "proposal_half_width"):
            if not getattr(self, name) > 0:
                raise ValueError(f"active_touch.{name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.prior_shrinkage <= 1:
            raise ValueError("active_touch.prior_shrinkage must be in [0, 1]")
        if self.table_clearance_m is not None and not np.isfinite(self.table_clearance_m):
            raise ValueError("active_touch.table_clearance_m must be a finite number (metres) "
                             f"or null, got {self.table_clearance_m}")
        if not -1 <= self.min_normal_z <= 1:
            raise ValueError("active_touch.min_normal_z must be in [-1, 1]")
        if self.top_normal_z is not None and not 0 < self.top_normal_z <= 1:
            raise ValueError("active_touch.top_normal_z must be in (0, 1] or null, got "
                             f"{self.top_normal_z}")
        if self.top_radius_m is not None and not self.top_radius_m > 0:
            raise ValueError(f"active_touch.top_radius_m must be > 0 or null, got "
                             f"{self.top_radius_m}")
        if self.free_space_candidates < 0 or not self.free_space_z > 0:
            raise ValueError("active_touch.free_space_candidates must be >= 0 and "
                             "free_space_z > 0")
        if (self.committee_weight < 0 or not self.committee_loss_ratio >= 1
                or self.committee_points < 1):
            raise ValueError("active_touch.committee_weight must be >= 0, committee_loss_ratio "
                             ">= 1 and committee_points >= 1")
        if self.objective not in OBJECTIVE_UNITS:
            raise ValueError(f"active_touch.objective must be one of {', '.join(OBJECTIVE_UNITS)}, "
                             f"got {self.objective!r}")
        if self.variance_points < 1:
            raise ValueError(f"active_touch.variance_points must be >= 1, got "
                             f"{self.variance_points}")
        if self.objective != "information" and self.committee_weight > 0:
            raise ValueError("active_touch.committee_weight adds nats: it needs objective "
                             "'information'")
        if self.proposal_half_width > 1.0:
            raise ValueError("active_touch.proposal_half_width must be <= 1 (the decoder's box), "
                             f"got {self.proposal_half_width}")
        if self.projection_steps < 0 or self.min_separation_m < 0:
            raise ValueError("active_touch.projection_steps and min_separation_m "
                             "must be >= 0")


@dataclass
class TouchCandidates:
    """Ranked candidate touches, best first (normalised frame of the fitted shape)."""

    points: np.ndarray  # (C, 3) on the predicted surface
    normals: np.ndarray  # (C, 3) outward unit normals (approach along -normal)
    scores: np.ndarray  # (C,) expected information of the touch (nats), or the surface
    # variance it is expected to remove (mm^2, averaged over the surface): config.objective
    surface_std: np.ndarray  # (C,) std of the surface position along the normal (normalised)
    levels: np.ndarray | None = None  # (C,) predicted SDF at the point: 0 on the surface, > 0
    # for a free-space candidate (how far in front of the predicted surface it lies)


def prior_precision(latents: torch.Tensor, shrinkage: float) -> torch.Tensor:
    """Inverse of the training codes' covariance, shrunk towards its mean variance (float64):
    a few hundred codes in 128 dimensions give a covariance too poorly conditioned to invert."""
    z = latents.detach().double()
    cov = torch.cov(z.T) if len(z) > 1 else torch.zeros(z.shape[1], z.shape[1], dtype=z.dtype)
    level = float(torch.diagonal(cov).mean()) if len(z) > 1 else 1.0
    level = level if level > 0 else 1.0
    cov = (1.0 - shrinkage) * cov + shrinkage * level * torch.eye(len(cov), dtype=z.dtype)
    return torch.linalg.inv(cov)


def sdf_jacobians(decoder: torch.nn.Module, latent: torch.Tensor, points: np.ndarray,
                  chunk: int = 4096) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sdf (N,), d sdf / d z (N, L), d sdf / d x (N, 3)) at ``points`` for code ``latent``.

    One backward pass per chunk: each point gets its own copy of the code, so the gradient
    with respect to that copy is that point's row of the Jacobian. float32, no autocast."""
    z = latent.detach().float().reshape(1, -1)
    sdf, jac_z, jac_x = [], [], []
    for part in np.array_split(np.asarray(points, np.float32),
                               max(1, int(np.ceil(len(points) / chunk)))):
        if not len(part):
            continue
        x = torch.as_tensor(part).requires_grad_(True)
        codes = z.expand(len(part), -1).clone().requires_grad_(True)
        with torch.enable_grad():
            out = decoder(x, codes)
            gz, gx = torch.autograd.grad(out.sum(), (codes, x))
        sdf.append(out.detach().numpy())
        jac_z.append(gz.numpy())
        jac_x.append(gx.numpy())
    if not sdf:
        size = z.shape[1]
        return np.zeros(0, np.float32), np.zeros((0, size), np.float32), np.zeros((0, 3), np.float32)
    return np.concatenate(sdf), np.concatenate(jac_z), np.concatenate(jac_x)


def posterior_covariance(prior_prec: torch.Tensor, data_jacobian: np.ndarray,
                         noise_std: float) -> torch.Tensor:
    """Laplace posterior covariance of the code (L, L), float64 (module docstring)."""
    J = torch.as_tensor(data_jacobian, dtype=torch.float64)
    precision = prior_prec + J.T @ J / noise_std**2
    return torch.cholesky_inverse(torch.linalg.cholesky(precision))


def _box_points(decoder: torch.nn.Module, latent: torch.Tensor, config: ActiveTouchConfig,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``proposal_points`` uniform points in the box of ``proposal_half_width`` and the
    predicted SDF there (forward only)."""
    w = config.proposal_half_width
    pts = rng.uniform(-w, w, size=(config.proposal_points, 3)).astype(np.float32)
    with torch.no_grad():
        return pts, decoder(torch.as_tensor(pts), latent.detach().float()).numpy()


def surface_proposals(decoder: torch.nn.Module, latent: torch.Tensor, config: ActiveTouchConfig,
                      rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points on the predicted zero level set and their outward normals (normalised frame)."""
    pts, sdf = _box_points(decoder, latent, config, rng)
    z = latent.detach().float()
    pts = pts[np.abs(sdf) < config.near_surface]
    grad = np.zeros_like(pts)
    for step in range(config.projection_steps + 1):
        if not len(pts):
            break
        x = torch.as_tensor(pts).requires_grad_(True)
        with torch.enable_grad():
            out = decoder(x, z)
            (g,) = torch.autograd.grad(out.sum(), (x,))
        sdf, grad = out.detach().numpy(), g.numpy()
        if step == config.projection_steps:
            break
        newton = sdf / np.maximum((grad**2).sum(axis=1), 1e-8)
        pts = np.clip(pts - newton[:, None] * grad, -1.0, 1.0).astype(np.float32)
    if not len(pts):
        return np.zeros((0, 3)), np.zeros((0, 3))
    norm = np.linalg.norm(grad, axis=1)
    keep = (np.abs(sdf) < config.on_surface) & (norm > 1e-6)
    return pts[keep].astype(np.float64), (grad[keep] / norm[keep, None]).astype(np.float64)


def patch_discs(points: np.ndarray, normals: np.ndarray, radius: float, count: int
                ) -> np.ndarray:
    """(C, count, 3): each candidate's centre and a ring of ``count`` - 1 points at 0.7
    ``radius`` in its tangent plane, where a touch there would see the surface."""
    ref = np.where(np.abs(normals[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    a = np.cross(normals, ref)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(normals, a)
    phi = 2.0 * np.pi * np.arange(count - 1) / max(count - 1, 1)
    ring = 0.7 * radius * (np.cos(phi)[None, :, None] * a[:, None] +
                           np.sin(phi)[None, :, None] * b[:, None])
    return np.concatenate([points[:, None], points[:, None] + ring], axis=1)


def code_posterior(decoder: torch.nn.Module, latent: torch.Tensor, prior_prec: torch.Tensor,
                   data_points: np.ndarray, config: ActiveTouchConfig, scale_m: float
                   ) -> torch.Tensor:
    """Laplace posterior covariance of the code given the observed surface ``data_points``."""
    _, J_data, _ = sdf_jacobians(decoder, latent, data_points)
    return posterior_covariance(prior_prec, J_data, config.noise_std_m / scale_m)


def committee_information(decoder: torch.nn.Module, members: list[torch.Tensor],
                          points: np.ndarray, levels: np.ndarray, noise_std: float,
                          clamp: float) -> np.ndarray:
    """(C,) mean over the committee's codes of the expected log-likelihood ratio (nats) of one
    surface observation at each candidate, current fit against member: (d / noise)^2 / 2 with
    d the member's SDF there less the current fit's level (clamped: beyond the clamp the
    decoder says only 'far'). Zero without members."""
    if not members or not len(points):
        return np.zeros(len(points))
    x = torch.as_tensor(np.asarray(points, np.float32))
    with torch.no_grad():
        sdf = torch.stack([decoder(x, z.detach().float()) for z in members]).double().numpy()
    d = np.clip(sdf, -clamp, clamp) - np.clip(np.asarray(levels, np.float64), -clamp, clamp)
    return (0.5 * (d / noise_std) ** 2).mean(axis=0)


def surface_variance_removed(G: torch.Tensor, sigma: torch.Tensor, surface_G: torch.Tensor,
                             noise: float) -> torch.Tensor:
    """(C,) the surface variance each candidate's patch is expected to remove, averaged over
    the surface samples (their displacement rows ``surface_G`` (S, L)), in the units of
    ``noise`` squared.

    Observing the patch (its rows G_c (m, L), noise ``noise``) takes the code covariance from
    Sigma to Sigma - Sigma G_c^T A^-1 G_c Sigma, A = noise^2 I + G_c Sigma G_c^T; a surface
    sample's variance g Sigma g^T falls by the same quadratic form in g, so the mean fall is
    tr(A^-1 G_c M G_c^T) with M = Sigma G_S^T G_S Sigma / S, one (L, L) matrix for every
    candidate."""
    if not len(surface_G) or not len(G):
        return torch.zeros(len(G), dtype=torch.float64)
    spread = sigma @ surface_G.T
    M = spread @ spread.T / len(surface_G)
    eye = torch.eye(G.shape[1], dtype=torch.float64)
    A = noise**2 * eye + G @ sigma @ G.transpose(1, 2)
    B = G @ M @ G.transpose(1, 2)
    return torch.diagonal(torch.linalg.solve(A, B), dim1=1, dim2=2).sum(dim=1).clamp_min(0.0)


def _displacement_rows(decoder: torch.nn.Module, latent: torch.Tensor, points: np.ndarray
                       ) -> tuple[np.ndarray, torch.Tensor]:
    """(sdf (N,), G (N, L) float64): the surface displacement per unit code change at each
    point, the SDF's change over its spatial slope."""
    sdf, J, gx = sdf_jacobians(decoder, latent, points)
    return sdf, torch.as_tensor(J / np.maximum(np.linalg.norm(gx, axis=1), 1e-6)[:, None],
                                dtype=torch.float64)


def rank_touches(decoder: torch.nn.Module, latent: torch.Tensor, prior_prec: torch.Tensor,
                 data_points: np.ndarray, points: np.ndarray, normals: np.ndarray,
                 config: ActiveTouchConfig, scale_m: float, levels: np.ndarray | None = None,
                 sigma: torch.Tensor | None = None, bonus: np.ndarray | None = None,
                 surface_points: np.ndarray | None = None,
                 rng: np.random.Generator | None = None) -> TouchCandidates:
    """Score candidate points by what touching there is worth (``config.objective``).

    ``data_points`` (N, 3): surface samples already observed (the fit's); ``points``/``normals``:
    the candidates, already filtered for reachability; ``scale_m``: metres per normalised unit
    (for the ``_m`` settings); ``levels``: the predicted SDF at each candidate (None: all on the
    surface; free-space candidates lie in front of it); ``sigma``: the code posterior if
    already computed (code_posterior). ``bonus`` (C,): nats added to each candidate's score (the
    committee's, committee_information). ``surface_points`` (S, 3): samples of the whole
    predicted surface, which objective "surface_variance" averages over (required there). A
    candidate where the predicted level set curves away from the tangent disc of the patch by
    more than ``max_patch_deviation_m`` is dropped: a rim or an edge gives a grazing contact,
    not a patch. ``rng`` draws the order of objective "uniform" (required there). Returns the
    rest best first."""
    noise = config.noise_std_m / scale_m
    if config.objective == "surface_variance" and surface_points is None:
        raise ValueError("objective 'surface_variance' needs the surface_points it averages over")
    if config.objective == "uniform" and rng is None:
        raise ValueError("objective 'uniform' needs the rng that draws its order")
    if sigma is None:
        sigma = code_posterior(decoder, latent, prior_prec, data_points, config, scale_m)
    if not len(points):
        empty = np.zeros(0)
        return TouchCandidates(np.zeros((0, 3)), np.zeros((0, 3)), empty, empty, empty)
    levels = np.zeros(len(points)) if levels is None else np.asarray(levels, np.float64)
    m = config.patch_points
    discs = patch_discs(points, normals, config.patch_radius_m / scale_m, m)
    sdf, G = _displacement_rows(decoder, latent, discs.reshape(-1, 3))
    flat = np.abs(sdf.reshape(len(points), m) - levels[:, None]).max(axis=1) <= \
        config.max_patch_deviation_m / scale_m
    G = G.reshape(len(points), m, -1)[torch.as_tensor(flat)]
    points, normals, levels = points[flat], normals[flat], levels[flat]
    variance = ((G[:, 0] @ sigma) * G[:, 0]).sum(dim=1).clamp_min(0.0).numpy()
    if config.objective == "uniform":
        scores = rng.random(len(points))
    elif config.objective == "surface_variance":
        _, surface_G = _displacement_rows(decoder, latent, surface_points)
        scores = (surface_variance_removed(G, sigma, surface_G, noise)
                  * (1000.0 * scale_m) ** 2).numpy()  # normalised^2 -> mm^2
    else:
        gram = G @ sigma @ G.transpose(1, 2) / noise**2
        eye = torch.eye(m, dtype=torch.float64)
        scores = 0.5 * torch.linalg.slogdet(eye + gram)[1].numpy()
    if bonus is not None:
        scores = scores + np.asarray(bonus, np.float64)[flat]
    order = np.argsort(-scores, kind="stable")
    return TouchCandidates(points[order], normals[order], scores[order],
                           np.sqrt(variance[order]), levels[order])


def free_space_proposals(decoder: torch.nn.Module, latent: torch.Tensor, sigma: torch.Tensor,
                         config: ActiveTouchConfig, rng: np.random.Generator
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points outside the predicted shape where the surface may be all the same: (points,
    outward directions, predicted SDF), normalised frame.

    Surface candidates cannot propose a part the fit has not found (a handle: the predicted
    surface has no points there, and the wall behind it is certain). Under the posterior
    ``sigma`` the SDF at x has std sqrt(J Sigma J^T); a point with 0 < sdf < near_surface
    whose SDF is within ``free_space_z`` of those stds of zero is a candidate, approached
    along the SDF gradient (from where the handle would be seen first)."""
    pts, sdf = _box_points(decoder, latent, config, rng)
    pts = pts[(sdf > config.on_surface) & (sdf < config.near_surface)]
    if not len(pts):
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    sdf, J, gx = sdf_jacobians(decoder, latent, pts)
    Jt = torch.as_tensor(J, dtype=torch.float64)
    std = ((Jt @ sigma) * Jt).sum(dim=1).clamp_min(0.0).sqrt().numpy()
    norm = np.linalg.norm(gx, axis=1)
    keep = (sdf < config.free_space_z * std) & (norm > 1e-6)
    return (pts[keep].astype(np.float64), (gx[keep] / norm[keep, None]).astype(np.float64),
            sdf[keep].astype(np.float64))


def spread_out(points: np.ndarray, count: int, spacing: float) -> np.ndarray:
    """Indices of up to ``count`` of ``points`` (ranked best first), greedily skipping any
    within ``spacing`` of one already chosen: if the best region cannot be touched, the
    next suggestion is elsewhere."""
    chosen: list[int] = []
    for i in range(len(points)):
        if len(chosen) >= count:
            break
        if not chosen or np.min(np.linalg.norm(points[chosen] - points[i], axis=1)) >= spacing:
            chosen.append(i)
    return np.asarray(chosen, dtype=int)


def approachable(decoder: torch.nn.Module, latent: torch.Tensor, points: np.ndarray,
                 normals: np.ndarray, config: ActiveTouchConfig, scale_m: float,
                 clamp: float = 0.1, sensor: TacTipGeometry | None = None,
                 held_up: bool | np.ndarray = True) -> np.ndarray:
    """Mask of candidates the sensor can press along their normal on the predicted shape: its
    centre, from contact (the skin radius out) to the body length behind (``sensor``: the
    shared TacTip geometry by default), stays
    ``approach_clearance`` x its radius from the predicted surface (else the body enters the
    object: inside a mug, under a handle), and the surface holds up the whole patch (points
    1 mm under its disc are inside; on a rim they are not, and the contact grazes). ``clamp``:
    the decoder's SDF clamp (the fit recipe's), beyond which its SDF says only "far".
    ``held_up`` False: free-space candidates (free_space_proposals), where the predicted shape
    has no surface to hold the patch by definition; only the approach is checked (a mask: per
    candidate, e.g. those pressed from above, ActiveTouchConfig.top_normal_z)."""
    if not len(points):
        return np.zeros(0, bool)
    sensor = sensor or TacTipGeometry.from_yaml()
    radius = sensor.skin_radius_m / scale_m
    d = radius + np.linspace(0.0, sensor.body_length_m / scale_m, config.approach_samples)
    axis = points[:, None] + d[None, :, None] * normals[:, None]
    under = patch_discs(points, normals, config.patch_radius_m / scale_m,
                        config.patch_points)[:, 1:] - 0.001 / scale_m * normals[:, None]
    x = np.concatenate([axis.reshape(-1, 3), under.reshape(-1, 3)])
    with torch.no_grad():
        sdf = decoder(torch.as_tensor(x, dtype=torch.float32), latent.detach().float()).numpy()
    on_axis = sdf[: axis.shape[0] * axis.shape[1]].reshape(axis.shape[:2])
    below = sdf[axis.shape[0] * axis.shape[1]:].reshape(under.shape[:2])
    beyond = np.abs(axis).max(axis=2) > 1.0  # outside the box nothing is predicted
    clear = (on_axis >= config.approach_clearance * min(radius, clamp)) | beyond
    return clear.all(axis=1) & ((below < 0).all(axis=1) | ~np.asarray(held_up, bool))


def far_from(points: np.ndarray, touched: np.ndarray, distance: float) -> np.ndarray:
    """Mask of ``points`` farther than ``distance`` from every touched point."""
    if not len(touched) or distance <= 0 or not len(points):
        return np.ones(len(points), bool)
    d, _ = cKDTree(touched).query(points, k=1)
    return d > distance
