"""Next-best touches (issue #14) on a Reconstructor's current fit, in the world frame.

The scoring itself is active_touch.py (uncertainty from a Laplace posterior of the latent code,
expected information of a patch); this module picks the candidates the robot could press on
given the placement in use, the table and the touches so far, and ranks them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch

from touchsdf_recon.active_touch import (
    TouchCandidates,
    approachable,
    code_posterior,
    committee_information,
    far_from,
    free_space_proposals,
    rank_touches,
    spread_out,
    surface_proposals,
)
from touchsdf_recon.latent_fit import data_losses
from touchsdf_recon.meshing import transform_vertices

if TYPE_CHECKING:
    from touchsdf_recon.reconstructor import Reconstructor


@dataclass
class TouchSuggestion:
    """Ranked next touches in the world frame (metres), best first, and what they came from."""

    points: np.ndarray  # (C, 3) predicted surface points
    normals: np.ndarray  # (C, 3) outward unit normals: approach along -normal
    scores: np.ndarray  # (C,) what a touch there is worth, nats or mm^2 (active_touch.objective)
    surface_std_m: np.ndarray  # (C,) std of the surface position along the normal
    num_touches: int  # touches of the fit they come from
    time_s: float  # what the decision took (uncertainty + scoring)
    # how many candidates each stage left (POOL_STAGES): why the suggestions are few, if they are
    pool: dict[str, int] = field(default_factory=dict)


# the stages of suggest_touches, in order: points on the predicted surface (surface proposals
# and free-space ones), those above the table, not approached from below and away from the
# touches, those of them (up to 2x the candidates asked for) a press fits, those not on an edge
# (rank_touches), and the suggestions offered (spread apart)
POOL_STAGES = ("proposed", "placeable", "pressable", "flat", "offered")


def committee_members(recon: Reconstructor, rng: np.random.Generator) -> list[torch.Tensor]:
    """The committee's codes (Reconstructor.committee) that still explain the touches: data
    loss on up to committee_points of the current samples at most committee_loss_ratio x the
    current fit's (known placement only: a placement hypothesis is not a code alone)."""
    cfg = recon.config.active_touch
    if recon.estimating or not recon.committee:
        return []
    points, sdf, bound = recon.all_samples()
    pick = rng.choice(len(points), min(cfg.committee_points, len(points)), replace=False)
    losses = data_losses(recon.decoder, [recon.latent, *recon.committee], points[pick],
                         sdf[pick], None if bound is None else bound[pick], recon.fit_config)
    return [z for z, loss in zip(recon.committee, losses[1:], strict=True)
            if loss <= cfg.committee_loss_ratio * losses[0]]


def suggest_touches(recon: Reconstructor, count: int = 8) -> TouchSuggestion:
    """The ``count`` most informative next touches on the current fit (active_touch.py).

    Candidates lie on the predicted surface at the placement in use, above the table, not
    approached from below, away from every touched point, and where a press fits the
    predicted shape (active_touch.approachable); the robot judges the rest (its reach).
    ValueError before the first fit."""
    if recon.latent is None or not recon.patches:
        raise ValueError("nothing fitted yet: no touch to suggest")
    started = time.perf_counter()
    cfg = recon.config.active_touch
    rng = np.random.default_rng([cfg.seed, len(recon.patches)])
    pose, scale = recon.placement()
    told_to_object = np.eye(4)
    if recon.estimating and recon.hypotheses:
        told_to_object = np.linalg.inv(recon.hypotheses[0].matrix(recon.up_normalised()))
    touched = np.concatenate([p.points[p.sdf == 0] for p in recon.patches.values()])
    observed = touched[rng.choice(len(touched), min(cfg.data_points, len(touched)),
                                  replace=False)]
    observed = observed @ told_to_object[:3, :3].T + told_to_object[:3, 3]
    sigma = code_posterior(recon.decoder, recon.latent, recon.prior_precision(), observed, cfg,
                           scale)
    touched_w = recon.to_world_told(touched)

    pool = dict.fromkeys(POOL_STAGES, 0)

    def reachable(points: np.ndarray, normals: np.ndarray, wanted: int, held_up: bool
                  ) -> np.ndarray:
        """Up to ``wanted`` of the candidates: above the table, not from below, away from the
        touches, and a press fits the predicted shape."""
        points_w = transform_vertices(points, pose, scale)
        normals_w = normals @ pose[:3, :3].T
        normal_z = normals_w[:, 2]  # the outward normals' world z
        table_z = recon.config.support.table_z_m
        keep = (points_w[:, 2] - table_z >= cfg.min_height_m) & (normal_z >= cfg.min_normal_z)
        if cfg.table_clearance_m is not None:
            keep &= (recon.sensor.lowest_z_at_contact(points_w, normals_w) - table_z
                     >= cfg.table_clearance_m)
        keep = np.flatnonzero(keep & far_from(points_w, touched_w, cfg.min_separation_m))
        pool["proposed"] += len(points)
        pool["placeable"] += len(keep)
        if len(keep) > 2 * wanted:
            keep = np.sort(rng.choice(keep, 2 * wanted, replace=False))
        tested = held_up
        if held_up and cfg.top_normal_z is not None:  # pressed from above: found wherever it is
            top = normal_z[keep] >= cfg.top_normal_z
            if cfg.top_radius_m is not None:  # ... if it lies about the placement's axis
                top &= np.linalg.norm(points_w[keep, :2] - pose[:2, 3], axis=1) <= cfg.top_radius_m
            tested = ~top
        keep = keep[approachable(recon.decoder, recon.latent, points[keep], normals[keep], cfg,
                                 scale, recon.fit_config.clamp, recon.sensor, tested)]
        pool["pressable"] += len(keep)
        if len(keep) > wanted:
            keep = np.sort(rng.choice(keep, wanted, replace=False))
        return keep

    points, normals = surface_proposals(recon.decoder, recon.latent, cfg, rng)
    surface = points[rng.choice(len(points), min(cfg.variance_points, len(points)),
                                replace=False)] if cfg.objective == "surface_variance" else None
    keep = reachable(points, normals, cfg.candidates, True)
    points, normals, levels = points[keep], normals[keep], np.zeros(len(keep))
    if cfg.free_space_candidates:
        free, free_normals, free_levels = free_space_proposals(recon.decoder, recon.latent,
                                                               sigma, cfg, rng)
        keep = reachable(free, free_normals, cfg.free_space_candidates, False)
        points = np.concatenate([points, free[keep]])
        normals = np.concatenate([normals, free_normals[keep]])
        levels = np.concatenate([levels, free_levels[keep]])
    bonus = None
    if cfg.committee_weight > 0:
        members = committee_members(recon, rng)
        bonus = cfg.committee_weight * committee_information(
            recon.decoder, members, points, levels, cfg.noise_std_m / scale,
            recon.fit_config.clamp)
    ranked: TouchCandidates = rank_touches(
        recon.decoder, recon.latent, recon.prior_precision(), observed, points, normals, cfg,
        scale, levels=levels, sigma=sigma, bonus=bonus, surface_points=surface, rng=rng)
    top = spread_out(transform_vertices(ranked.points, pose, scale), max(0, int(count)),
                     cfg.suggestion_spacing_m)
    pool["flat"], pool["offered"] = len(ranked.points), len(top)
    # a free-space target's press must reach the predicted surface behind it (3 std: the sim's
    # search distance, session.search_distance)
    surface_std = np.maximum(ranked.surface_std[top], ranked.levels[top] / 2.0)
    return TouchSuggestion(
        points=transform_vertices(ranked.points[top], pose, scale),
        normals=ranked.normals[top] @ pose[:3, :3].T, scores=ranked.scores[top],
        surface_std_m=surface_std * scale, num_touches=recon.last_fit.num_touches,
        time_s=time.perf_counter() - started, pool=pool)

