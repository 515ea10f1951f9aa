"""Placement from touch: fit the object's pose and size together with its latent code.

recon is told only a prior placement (where the object stands, roughly how big it is); the fit
estimates a similarity transform of the normalised frame relative to that prior,

    p_prior = delta + sigma * R(yaw about up) R(tilt) * p_object,

with the latent code, by minimising the same clamped L1 as the latent fit (targets scale by
1/sigma). A bad start is the usual failure (a mug's handle on the wrong side stays there), so
a search starts several hypotheses, their yaws spread over the circle times a few sizes, each
placed first by forward passes alone (the training code that best explains the samples at its
yaw; standing on the table at its size, at the best offset of a grid along it), and keeps the
best by successive halving: all hypotheses run side by side in one batched decoder
pass, and at each rung (Adam restarted) the worse half by windowed loss on the same point
subsets is dropped; the survivors are then refined a while longer (the polish).
Survivors of one fit are warm starts of the next, beside fresh hypotheses when a new search is
due (the touch count has doubled since the last), so a warm start that went wrong early does
not stay wrong. All in the prior's normalised frame (units: normalised, radians); rclpy-free.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from touchsdf_recon.latent_fit import FitConfig, StopCheck, check_stop
from touchsdf_recon.losses import bounded_clamped_l1
from touchsdf_recon.precision import decoder_autocast, use_bf16


@dataclass(frozen=True)
class PlacementConfig:
    """How recon estimates the placement (config/recon.yaml `placement:`)."""

    mode: str = "known"  # known: the told placement is the truth; estimate: fit it (below)
    yaw_hypotheses: int = 8  # fresh hypotheses per search, yaws evenly spread over 360 deg
    yaw_known: bool = False  # the told yaw is right: fresh hypotheses all start at yaw 0
    # fresh hypotheses start at each of these sizes relative to the told one (times each yaw):
    # a fit does not find a wrong size by itself (the latent bends the shape to fit instead)
    scale_hypotheses: tuple[float, ...] = (0.85, 1.0, 1.18)
    survivors: int = 2  # hypotheses carried to the next fit as warm starts
    # fresh hypotheses start from: "matched" per yaw, the training code that best explains the
    # samples turned to that yaw at the told size and centre (all sizes of the yaw share it);
    # "mean" the mean training code (results.md, "Placement from touch", measures both)
    code_starts: str = "matched"
    code_points: int = 128  # samples that score the training codes per yaw (forward only)
    # fresh hypotheses stand on the table at their size and start at the best of
    # offset_steps^2 offsets along it within +-offset_range (normalised units; 0.1 = 2 cm at
    # 0.2 m), scored by forward passes; 1: all at the told centre (no registration)
    offset_steps: int = 5
    offset_range: float = 0.1
    # where that grid is centred along the table: the told centre, or the axis of the touched
    # walls (a circle fitted to the side-facing patch points: within 1 mm of a bottle's or a
    # cup's true centre where the search ended 16-27 mm off; touch_axis_centre), the told
    # centre where the walls touched do not go round far enough to place it; "shape_axis":
    # each training code scored, and each start placed, with its own shape's body axis
    # (shape_axes.py: a mug's is 13-22 mm off its box centre, a camera's 11-19) on that axis
    offset_centre: str = "told"
    # a search fits only the fresh hypotheses whose placed start (code and offset above)
    # has the lowest forward loss, this many of them (0: all yaw x size starts), or this many
    # of each yaw (fresh_keep_per_yaw: every yaw keeps its best sizes)
    fresh_keep: int = 0
    fresh_keep_per_yaw: bool = False
    search_iterations: int = 300  # iterations of a search (all rungs of the halving)
    refine_iterations: int = 120  # iterations of a fit without a search (survivors only)
    # after a search, its survivors are refined this many iterations more in the same fit (as
    # the next fit would, warm): the halving's last rung gives them only its share. 0: off
    # (better by every measure over three draws with 120: results.md, "Placement from touch")
    polish_iterations: int = 120
    # at the first this many rungs' ends of a search, every hypothesis left restarts its code
    # from the training code that best explains the samples at the placement it has reached
    # (the placement converges from a start 30 deg off, the code it dragged along does not);
    # 0: off (mixed over three draws, better procedural F@1%, worse real ratios: results.md,
    # "Placement from touch")
    rematch_rungs: int = 0
    # with rematch_rungs: the restarted copies join the hypotheses beside the ones they were
    # copied from, and the halving keeps whichever explain the touches better (the restart
    # helps where the code went wrong, hurts where it had not: results.md); false: replace them
    rematch_compete: bool = False
    # a search's first iterations move only the placement of the fresh hypotheses, their codes
    # held (a rigid registration of each start's shape), then codes and placement together;
    # 0: off (60 measured worse on real objects: results.md, "Placement from touch")
    register_iterations: int = 0
    # a search's fresh hypotheses pay anchor_weight * ||z - z_start||^2 beside the latent
    # regulariser (z_start: the code each started from), so a start cannot bend its shape far
    # to fit a wrong placement and the halving's losses tell placements apart; warm starts and
    # the polish are free of it (0: off)
    anchor_weight: float = 0.0
    # a search also starts at the told placement itself (yaw 0, the told size) from the mean code
    # and this many training codes that best explain the samples there, the known placement's
    # own starts: where the told centre and size are right and only the yaw is open, those
    # compete with the turned starts (0: off; results.md, "Placement from touch")
    told_code_starts: int = 0
    points_per_hypothesis: int = 384  # samples per hypothesis per iteration (shared subset)
    lr_latent: float = 0.01  # Adam step sizes: latent code, fresh hypotheses
    lr_latent_warm: float = 0.002  # ... latent code, warm-started hypotheses
    lr_translation: float = 0.004  # normalised units per step
    lr_rotation: float = 0.01  # radians per step (yaw and tilt)
    lr_log_scale: float = 0.004  # log relative scale per step
    max_translation: float = 0.4  # |delta| per axis (normalised units; 2 cm at 0.2 m = 0.1)
    max_scale_change: float = 1.5  # sigma within [1/x, x] of the told size
    # Tilt free as well (the object may lean, or the table normal is not world +z); off by
    # default: with the told tilt right, leaving it free let a camera lean 11 deg
    estimate_tilt: bool = False
    max_tilt_deg: float = 20.0  # |tilt| per horizontal axis
    # The object stands on the table (world z = support.table_z_m): free space below the plane
    # bounds the size and height from below (touches from above never reach the bottom), and
    # the object's lowest point rests on it (contact_weight * the smallest SDF just above it).
    on_table: bool = True
    contact_weight: float = 1.0
    contact_radius: float = 0.6  # footprint searched for the contact (normalised units)
    contact_samples: int = 96  # points of that footprint, 1 mm above the table
    window: int = 20  # iterations per loss window (the halving's score)
    # The size principle: random touches land evenly over the outer surface, so of two
    # hypotheses that explain the samples as well, the one with less of it (fewer places the
    # touches could have landed) explains where they landed better; a shape too large bends
    # its code to pass through the touches (a guitar 43 % too large: 6.7x the true surface
    # area, 63 % of it > 3 cm from every touch, the true one's 3 %). The halving and the final
    # choice rank by loss * hull area^area_exponent * (1 + untouched_weight * the fraction of
    # the surface farther than untouched_radius from every touch) (0, 0: off;
    # Hypothesis.loss stays the fit loss). Both from untouched_probes random points of each
    # hypothesis's object box: the convex hull of those inside it (SDF < untouched_shell),
    # told frame, and those on its surface (|SDF| < untouched_shell).
    area_exponent: float = 1.0
    untouched_weight: float = 0.0
    untouched_radius: float = 0.15  # told normalised units (0.15 = 3 cm at 0.2 m)
    untouched_probes: int = 4096
    untouched_shell: float = 0.02
    seed: int = 0

    def __post_init__(self) -> None:
        if self.mode not in ("known", "estimate"):
            raise ValueError(f"placement mode must be 'known' or 'estimate', got {self.mode!r}")
        if self.code_starts not in ("mean", "matched"):
            raise ValueError(f"code_starts must be 'mean' or 'matched', got {self.code_starts!r}")
        if self.offset_centre not in ("told", "touches", "shape_axis"):
            raise ValueError(f"offset_centre must be 'told', 'touches' or 'shape_axis', got "
                             f"{self.offset_centre!r}")
        if self.offset_centre == "shape_axis" and self.code_starts != "matched":
            raise ValueError("offset_centre 'shape_axis' places each matched code by its own "
                             "shape's axis: it needs code_starts 'matched'")
        if self.code_points < 16:
            raise ValueError("code_points must be >= 16")
        if self.offset_steps < 1 or not 0 <= self.offset_range <= self.max_translation:
            raise ValueError("offset_steps must be >= 1 and offset_range in [0, max_translation]")
        if self.fresh_keep < 0:
            raise ValueError("fresh_keep must be >= 0 (0: fit every fresh hypothesis)")
        if self.yaw_hypotheses < 1 or self.survivors < 1 or self.register_iterations < 0:
            raise ValueError("yaw_hypotheses and survivors must be >= 1, register_iterations "
                             ">= 0")
        if self.search_iterations < 1 or self.refine_iterations < 1 or self.window < 1:
            raise ValueError("search_iterations, refine_iterations and window must be >= 1")
        if (self.untouched_weight < 0 or self.area_exponent < 0 or self.untouched_radius <= 0
                or self.untouched_probes < 64 or self.untouched_shell <= 0):
            raise ValueError("untouched_weight, area_exponent must be >= 0, untouched_radius and "
                             "untouched_shell > 0, untouched_probes >= 64")
        if not self.anchor_weight >= 0 or self.told_code_starts < 0:
            raise ValueError("anchor_weight and told_code_starts must be >= 0 (0: off)")
        if self.polish_iterations < 0 or self.rematch_rungs < 0:
            raise ValueError("polish_iterations and rematch_rungs must be >= 0 (0: off)")
        if not self.scale_hypotheses or not all(
                1 / self.max_scale_change <= x <= self.max_scale_change
                for x in self.scale_hypotheses):
            raise ValueError("scale_hypotheses must be a non-empty list within "
                             "[1/max_scale_change, max_scale_change]")
        if self.points_per_hypothesis < 16:
            raise ValueError("points_per_hypothesis must be >= 16")
        if not (self.max_translation > 0 and self.max_scale_change >= 1
                and 0 <= self.max_tilt_deg <= 45):
            raise ValueError("max_translation > 0, max_scale_change >= 1 and max_tilt_deg in "
                             "[0, 45] required")
        for name in ("lr_latent", "lr_latent_warm", "lr_translation", "lr_rotation",
                     "lr_log_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")


@dataclass
class Hypothesis:
    """One candidate: latent code and the placement relative to the prior (normalised frame)."""

    latent: torch.Tensor  # (L,)
    delta: np.ndarray = field(default_factory=lambda: np.zeros(3))  # translation
    yaw: float = 0.0  # radians about the prior's up axis
    tilt: np.ndarray = field(default_factory=lambda: np.zeros(2))  # radians about the 2 horizontals
    log_scale: float = 0.0  # log sigma
    loss: float = math.inf  # final objective on all samples
    warm: bool = False  # started from an earlier fit

    def matrix(self, up: np.ndarray) -> np.ndarray:
        """4x4 similarity object frame -> prior normalised frame."""
        t = torch.as_tensor
        rot = _rotation(t(up, dtype=torch.float64), t([self.yaw], dtype=torch.float64),
                        t(self.tilt[None], dtype=torch.float64))[0].numpy()
        m = np.eye(4)
        m[:3, :3] = math.exp(self.log_scale) * rot
        m[:3, 3] = self.delta
        return m


@dataclass
class PlacementFit:
    """Outcome of one joint fit: hypotheses best first, and what it took."""

    hypotheses: list[Hypothesis]
    iterations: int
    time_s: float
    searched: bool  # fresh hypotheses took part

    @property
    def best(self) -> Hypothesis:
        return self.hypotheses[0]


def horizontal_axes(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to ``up`` and to each other (the tilt axes)."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    seed = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    a = np.cross(up, seed)
    a /= np.linalg.norm(a)
    return a, np.cross(up, a)


def _rodrigues(axis_angle: torch.Tensor) -> torch.Tensor:
    """(K, 3) rotation vectors -> (K, 3, 3) matrices, differentiable at 0."""
    theta = axis_angle.norm(dim=1, keepdim=True).clamp_min(1e-12)
    k = axis_angle / theta
    zero = torch.zeros_like(k[:, 0])
    kx = torch.stack([torch.stack([zero, -k[:, 2], k[:, 1]], 1),
                      torch.stack([k[:, 2], zero, -k[:, 0]], 1),
                      torch.stack([-k[:, 1], k[:, 0], zero], 1)], 1)
    s, c = torch.sin(theta)[:, :, None], torch.cos(theta)[:, :, None]
    eye = torch.eye(3, dtype=axis_angle.dtype).expand_as(kx)
    return eye + s * kx + (1 - c) * (kx @ kx)


def _rotation(up: torch.Tensor, yaw: torch.Tensor, tilt: torch.Tensor) -> torch.Tensor:
    """R = R(yaw about up) R(tilt0 a + tilt1 b), (K, 3, 3)."""
    a, b = (torch.as_tensor(v, dtype=up.dtype) for v in horizontal_axes(up.numpy()))
    r_yaw = _rodrigues(yaw[:, None] * up[None])
    r_tilt = _rodrigues(tilt[:, :1] * a[None] + tilt[:, 1:] * b[None])
    return r_yaw @ r_tilt


def fresh_yaws(config: PlacementConfig) -> list[float]:
    """The yaws (radians) of a search's fresh hypotheses: evenly spread, or the told one."""
    n = 1 if config.yaw_known else config.yaw_hypotheses
    return [2 * math.pi * i / n for i in range(n)]


def fresh_hypotheses(config: PlacementConfig, start_latent: torch.Tensor,
                     yaw_latents: list[torch.Tensor] | None = None) -> list[Hypothesis]:
    """The search's cold starts: the prior placement at each of fresh_yaws times each size,
    from ``start_latent`` (the mean code) or, per yaw, from ``yaw_latents`` (matched_codes)."""
    yaws = fresh_yaws(config)
    latents = yaw_latents if yaw_latents is not None else [start_latent] * len(yaws)
    if len(latents) != len(yaws):
        raise ValueError(f"{len(latents)} yaw latents for {len(yaws)} yaws")
    return [Hypothesis(code.detach().float().clone(), yaw=yaw, log_scale=math.log(size))
            for size in config.scale_hypotheses for yaw, code in zip(yaws, latents, strict=True)]


@dataclass(frozen=True)
class StartSamples:
    """A fixed random subset of the fit samples that scores starts by forward passes alone
    (clamped L1 in told units, lower bounds one-sided, as the fit's objective)."""

    points: torch.Tensor  # (M, 3) told normalised frame
    sdf: torch.Tensor  # (M,)
    lower_bound: torch.Tensor  # (M,) bool
    up: torch.Tensor  # (3,) unit table normal

    @staticmethod
    def pick(points: np.ndarray, sdf: np.ndarray, up: np.ndarray, subset: int,
             lower_bound: np.ndarray | None = None, seed: int = 0) -> StartSamples:
        pick = np.random.default_rng(seed).choice(len(points), min(subset, len(points)),
                                                  replace=False)
        bound = (np.zeros(len(points), bool) if lower_bound is None
                 else np.asarray(lower_bound, dtype=bool))
        up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        return StartSamples(torch.as_tensor(np.asarray(points)[pick], dtype=torch.float32),
                            torch.as_tensor(np.asarray(sdf)[pick], dtype=torch.float32),
                            torch.as_tensor(bound[pick]), torch.as_tensor(up).float())

    def losses(self, decoder: torch.nn.Module, hypotheses: list[Hypothesis],
               latents: torch.Tensor, fit_config: FitConfig, chunk: int = 64) -> torch.Tensor:
        """(K,) loss of each hypothesis's placement with the matching row of ``latents``."""
        rot = _rotation(self.up, torch.as_tensor([h.yaw for h in hypotheses], dtype=torch.float32),
                        torch.as_tensor(np.stack([h.tilt for h in hypotheses]), dtype=torch.float32))
        sigma = torch.exp(torch.as_tensor([h.log_scale for h in hypotheses], dtype=torch.float32))
        delta = torch.as_tensor(np.stack([h.delta for h in hypotheses]), dtype=torch.float32)
        out = []
        with torch.no_grad(), decoder_autocast(fit_config.bf16):
            for k in range(0, len(hypotheses), chunk):
                r_, d_, s_ = rot[k:k + chunk], delta[k:k + chunk], sigma[k:k + chunk]
                q = torch.einsum("kij,kmi->kmj", r_, self.points[None] - d_[:, None])
                pred = decoder(q / s_[:, None, None], latents[k:k + chunk]).float()
                out.append(bounded_clamped_l1(pred * s_[:, None], self.sdf, self.lower_bound,
                                              fit_config.clamp, dim=1))
        return torch.cat(out)


def matched_codes(decoder: torch.nn.Module, codes: torch.Tensor, samples: StartSamples,
                  hypotheses: list[Hypothesis], fit_config: FitConfig) -> list[torch.Tensor]:
    """Per hypothesis, the code of ``codes`` (C, L) that best explains ``samples`` in that
    hypothesis's object frame: a fresh hypothesis then starts near a shape the decoder knows at
    its own pose, as the known placement's training-code starts do. Forward passes only
    (len(hypotheses) x C x subset points)."""
    best = []
    for h in hypotheses:
        losses = samples.losses(decoder, [h] * len(codes), codes, fit_config)
        best.append(codes[int(losses.argmin())].clone())
    return best


def touch_axis_centre(points: np.ndarray, normals: np.ndarray, up: np.ndarray,
                      max_normal_up: float = 0.5, min_arc_deg: float = 120.0,
                      trim_rounds: int = 2) -> np.ndarray | None:
    """The centre along the table (a vector orthogonal to ``up``, same frame and units as
    ``points``) of the circle that best fits the side-facing touched points (|n . up| below
    ``max_normal_up``) seen from above: the axis of a bottle, can or cup, the body of a mug.
    None where those points' normals cover less than ``min_arc_deg`` of the circle (one wall
    does not place an axis) or there are fewer than 3. Algebraic least squares (Kasa), refit
    ``trim_rounds`` times without the points whose distance from the centre is an outlier
    (3 MADs, at least 2 % of the radius): a handle's faces pulled a mug's axis 2 % of its
    diagonal towards it."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    pts, nrm = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
    side = np.abs(nrm @ up) < max_normal_up
    if side.sum() < 3:
        return None
    a, b = horizontal_axes(up)
    u, v = pts[side] @ a, pts[side] @ b
    azimuth = np.sort(np.arctan2(nrm[side] @ b, nrm[side] @ a))
    gaps = np.diff(np.concatenate([azimuth, azimuth[:1] + 2 * np.pi]))
    if 2 * np.pi - gaps.max() < math.radians(min_arc_deg):
        return None
    cu, cv = _circle_centre(u, v)
    for _ in range(trim_rounds):  # drop what is off the body's circle (a handle), refit
        radius = np.hypot(u - cu, v - cv)
        spread = np.abs(radius - np.median(radius))
        keep = spread <= max(3 * 1.4826 * np.median(spread), 0.02 * np.median(radius))
        if keep.sum() < 3 or keep.all():
            break
        u, v = u[keep], v[keep]
        cu, cv = _circle_centre(u, v)
    return cu * a + cv * b


def _circle_centre(u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """Centre of the least-squares circle through (u, v) (algebraic fit, Kasa)."""
    design = np.stack([u, v, np.ones_like(u)], axis=1)
    (d, e, _), *_ = np.linalg.lstsq(design, -(u * u + v * v), rcond=None)
    return -d / 2, -e / 2


def standing_on_axis(hypotheses: list[Hypothesis], shape_axes: list[np.ndarray],
                     centre: np.ndarray, up: np.ndarray) -> list[Hypothesis]:
    """Each hypothesis moved along the table (``up``: its normal) so that its own shape's body
    axis (``shape_axes[k]``, object frame; shape_axes.code_axes), turned to its yaw and scaled
    to its size, stands on ``centre`` (told frame, along the table: touch_axis_centre). A mug
    whose handle widens its box then has its body, not its box centre, on the touched walls'
    axis, whichever side the handle is on."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    moved = []
    for h, axis in zip(hypotheses, shape_axes, strict=True):
        offset = h.matrix(up)[:3, :3] @ np.asarray(axis, dtype=np.float64)
        along = np.asarray(centre, dtype=np.float64) - offset
        along -= (along @ up) * up
        delta = np.asarray(h.delta, dtype=np.float64)
        moved.append(dataclasses.replace(h, delta=(delta @ up) * up + along))
    return moved


def axis_matched_starts(decoder: torch.nn.Module, codes: torch.Tensor, code_axes: np.ndarray,
                        samples: StartSamples, hypotheses: list[Hypothesis],
                        centre: np.ndarray, table_level: float,
                        fit_config: FitConfig) -> list[Hypothesis]:
    """Each hypothesis (its yaw and size) with the code of ``codes`` (C, L) that best explains
    ``samples`` standing with its own body axis (``code_axes`` (C, 3)) on the touched walls'
    axis ``centre`` and on the table (``table_level``) at that size: matched_codes with each
    code at the place its shape asks for. Scored per size, not at the told size only: a can
    told 20 % too large is explained best by a mug's smaller body, its handle in the air where
    nothing was touched. Returned standing on the axis along the table, their height as given
    (registered_offsets stands them on the table). Forward passes only (K x C x subset)."""
    up = samples.up.double().numpy()
    out = []
    for h in hypotheses:
        stand = (1.0 - math.exp(h.log_scale)) * table_level * up
        placed = standing_on_axis([dataclasses.replace(h, latent=c) for c in codes],
                                  list(code_axes), centre, up)
        scored = [dataclasses.replace(q, delta=q.delta + stand) for q in placed]
        i = int(samples.losses(decoder, scored, codes, fit_config).argmin())
        out.append(dataclasses.replace(placed[i], latent=codes[i].clone()))
    return out


def registered_offsets(decoder: torch.nn.Module, samples: StartSamples,
                       hypotheses: list[Hypothesis], table_level: float,
                       config: PlacementConfig, fit_config: FitConfig,
                       centre: np.ndarray | None = None) -> list[Hypothesis]:
    """Each hypothesis moved so that it stands on the table at its size (a size other than the
    told one, scaled about the told centre, would float or sink) and, over a square grid of
    ``offset_steps``^2 offsets along the table within +-``offset_range``, to the offset whose
    forward loss with its own code is lowest. The fit's clamp (0.1) leaves residuals further
    off the surface than that without a gradient, so a told centre 2 cm off (0.1 at 0.2 m)
    is found by this grid, not by the fit. ``centre`` (along the table, from the told centre;
    touch_axis_centre) moves the grid's centre, within max_translation. Forward passes only."""
    up = samples.up.double().numpy()
    a, b = horizontal_axes(up)
    steps = np.linspace(-config.offset_range, config.offset_range, config.offset_steps)
    grid = [i * a + j * b for i in steps for j in steps] if config.offset_steps > 1 else [0 * a]
    if centre is not None:
        shift = np.clip(np.asarray(centre, dtype=np.float64), -config.max_translation,
                        config.max_translation)
        grid = [g + shift for g in grid]
    moved, candidates = [], []
    for h in hypotheses:
        sigma = math.exp(h.log_scale)
        stand = (1.0 - sigma) * table_level * up  # bottom from sigma * level back to level
        base = dataclasses.replace(h, delta=np.asarray(h.delta, dtype=np.float64) + stand)
        moved.append(base)
        candidates += [dataclasses.replace(base, delta=base.delta + g) for g in grid]
    latents = torch.stack([c.latent.float() for c in candidates])
    losses = samples.losses(decoder, candidates, latents, fit_config).view(len(moved), len(grid))
    return [dataclasses.replace(m, delta=m.delta + grid[int(row.argmin())],
                                loss=float(row.min()))
            for m, row in zip(moved, losses, strict=True)]


def best_starts(decoder: torch.nn.Module, samples: StartSamples, hypotheses: list[Hypothesis],
                keep: int, fit_config: FitConfig, per_yaw: bool = False) -> list[Hypothesis]:
    """The ``keep`` hypotheses (of each yaw, ``per_yaw``) whose start explains ``samples``
    best (forward loss; a hypothesis already scored, by registered_offsets, keeps its score),
    in their given order: a fit costs about linearly in its hypotheses, a forward score almost
    nothing."""
    if keep <= 0 or keep >= len(hypotheses):
        return list(hypotheses)
    unscored = [i for i, h in enumerate(hypotheses) if not math.isfinite(h.loss)]
    scores = np.array([h.loss for h in hypotheses], dtype=np.float64)
    if unscored:
        latents = torch.stack([hypotheses[i].latent.float() for i in unscored])
        scores[unscored] = samples.losses(decoder, [hypotheses[i] for i in unscored], latents,
                                          fit_config).numpy()
    taken: dict[float | None, int] = {}  # kept so far per group (one group unless per_yaw)
    chosen = []
    for i in np.argsort(scores, kind="stable").tolist():
        group = round(hypotheses[i].yaw, 9) if per_yaw else None
        if taken.get(group, 0) < keep:
            taken[group] = taken.get(group, 0) + 1
            chosen.append(i)
    return [hypotheses[i] for i in sorted(chosen)]


# fit_placement's diagnostic hook: the starts (rung 0), then after each rung (rung from 1, the
# index in ``starts`` each hypothesis descends from, the hypotheses as they stand with their
# windowed mean loss, before the halving)
RungObserver = Callable[[int, list[int], list[Hypothesis]], None]


def fit_placement(decoder: torch.nn.Module, points: np.ndarray, sdf: np.ndarray,
                  up: np.ndarray, starts: list[Hypothesis], config: PlacementConfig,
                  fit_config: FitConfig, iterations: int | None = None,
                  lower_bound: np.ndarray | None = None,
                  contact_points: np.ndarray | None = None,
                  should_stop: StopCheck = None,
                  rematch: Callable[[list[Hypothesis]], list[torch.Tensor]] | None = None,
                  on_rung: RungObserver | None = None) -> PlacementFit:
    """Jointly fit latent and placement of every start; successive halving down to
    ``config.survivors``; returns them best first, each with its loss on all samples.

    ``points`` (N, 3) and ``sdf`` (N,) are the fit samples in the prior's normalised frame;
    ``up`` the table normal there. ``lower_bound`` (N,) bool marks samples whose target is only
    a lower bound (free space below the table). ``contact_points`` (C, 3): points just above
    the table where the object must rest (the smallest SDF among them is pulled to <= 0).
    ``iterations``: total budget (default: search_iterations when a start is fresh, else
    refine_iterations). ``should_stop`` is asked once per iteration; True raises
    :class:`~touchsdf_recon.latent_fit.FitCancelledError`. ``rematch`` (with
    ``config.rematch_rungs``) gives each hypothesis a fresh code for the placement it has
    reached (matched_codes), at the end of the first rematch_rungs rungs. ``on_rung`` (a
    diagnostic) sees every rung's hypotheses before the halving: see :data:`RungObserver`.
    """
    if not starts:
        raise ValueError("fit_placement needs at least one starting hypothesis")
    t0 = time.perf_counter()
    searched = any(not h.warm for h in starts)
    if iterations is None:
        iterations = config.search_iterations if searched else config.refine_iterations
    p_all = torch.as_tensor(np.asarray(points, dtype=np.float32))
    s_all = torch.as_tensor(np.asarray(sdf, dtype=np.float32))
    if p_all.dim() != 2 or p_all.shape[1] != 3 or s_all.shape != (len(p_all),) or not len(p_all):
        raise ValueError(f"points (N, 3) and sdf (N,) with N >= 1 required, got "
                         f"{tuple(p_all.shape)} and {tuple(s_all.shape)}")
    b_all = (torch.zeros(len(p_all), dtype=torch.bool) if lower_bound is None
             else torch.as_tensor(np.asarray(lower_bound, dtype=bool)))
    if b_all.shape != (len(p_all),):
        raise ValueError(f"lower_bound must have shape ({len(p_all)},), got {tuple(b_all.shape)}")
    contact = (None if contact_points is None or not len(contact_points)
               else torch.as_tensor(np.asarray(contact_points, dtype=np.float32)))
    up_t = torch.as_tensor(np.asarray(up, dtype=np.float64) / np.linalg.norm(up))
    rungs = max(1, math.ceil(math.log2(max(len(starts) / config.survivors, 1.0))) + 1)
    per_rung = max(config.window, iterations // rungs)
    max_tilt = math.radians(config.max_tilt_deg) if config.estimate_tilt else 0.0
    log_range = math.log(config.max_scale_change)
    clamp = fit_config.clamp
    bf16 = use_bf16(fit_config.bf16)  # resolved once, not per iteration

    alive = list(starts)
    start_index = {id(h): i for i, h in enumerate(starts)}
    if on_rung is not None:  # rung 0: the starts as given
        on_rung(0, list(range(len(starts))), list(starts))
    latent = torch.stack([h.latent.float() for h in alive]).clone().requires_grad_(True)
    delta = torch.as_tensor(np.stack([h.delta for h in alive]), dtype=torch.float32)
    yaw = torch.as_tensor([h.yaw for h in alive], dtype=torch.float32)
    tilt = torch.as_tensor(np.stack([h.tilt for h in alive]), dtype=torch.float32)
    log_s = torch.as_tensor([h.log_scale for h in alive], dtype=torch.float32)
    pose = [t.clone().requires_grad_(True) for t in (delta, yaw, tilt, log_s)]
    warm = torch.as_tensor([h.warm for h in alive])
    anchor = latent.detach().clone()  # each start's code (anchor_weight: fresh ones only)
    gen = torch.Generator().manual_seed(config.seed)
    n = len(p_all)
    m = min(config.points_per_hypothesis, n)
    total = 0

    def transformed(p: torch.Tensor, params) -> tuple[torch.Tensor, torch.Tensor]:
        d, y, t, ls = params
        rot = _rotation(up_t.float(), y, t if max_tilt > 0 else torch.zeros_like(t))
        inv_s = torch.exp(-ls)
        q = torch.einsum("kij,kmi->kmj", rot, p[None] - d[:, None, :]) * inv_s[:, None, None]
        return q, inv_s

    def told_sdf(p: torch.Tensor, params, lat: torch.Tensor) -> torch.Tensor:
        """(K, M) SDF in the told frame's units (sigma * object-frame SDF): residuals measured
        in the object frame would shrink as the object grows, a bias toward larger sizes."""
        q, inv_s = transformed(p, params)
        with decoder_autocast(bf16):
            pred = decoder(q, lat)
        return pred.float() / inv_s[:, None]

    untouched = None  # (P, 3) object-frame probes and the touched points, when weighted
    if config.untouched_weight > 0 or config.area_exponent > 0:
        touched = p_all[(s_all == 0) & ~b_all]
        if len(touched):
            probe_gen = torch.Generator().manual_seed(config.seed + 1)  # apart from gen
            keep = torch.randperm(len(touched), generator=probe_gen)[:4096]  # distances' cost
            probes = box_probes(config.untouched_probes, probe_gen)
            untouched = (probes, touched[keep])

    def ranked(losses: torch.Tensor, params, lat) -> torch.Tensor:
        """The halving's and the final choice's key: losses, raised by each hypothesis's
        surface area and untouched fraction (the size principle) where configured."""
        if untouched is None:
            return losses
        area, frac = surface_measures(decoder, lat.detach(), [t.detach() for t in params],
                                      up_t.float(), *untouched, config.untouched_shell,
                                      config.untouched_radius, bf16)
        key = losses * area ** config.area_exponent * (1.0 + config.untouched_weight * frac)
        return torch.nan_to_num(key, nan=math.inf)  # a loss of 0 times no hull: last

    def objective(p, s, b, params, lat, with_contact=True, anchored=True):
        with_contact = contact is not None and with_contact
        # one decoder call for the fit samples and the contact points: each call re-casts the
        # frozen weights under autocast, which costs a small batch as much as its matmuls
        pred = told_sdf(torch.cat([p, contact]) if with_contact else p, params, lat)
        err = bounded_clamped_l1(pred[:, :len(p)], s, b, clamp, dim=1)
        reg = fit_config.reg_weight * lat.float().pow(2).sum(dim=1)
        if config.anchor_weight > 0 and anchored:
            drift = (lat.float() - anchor).pow(2).sum(dim=1)
            reg = reg + config.anchor_weight * torch.where(warm, 0.0, drift)
        if with_contact:
            lowest = pred[:, len(p):].min(dim=1).values
            err = err + config.contact_weight * torch.relu(lowest)
        return err + reg

    rung = 0
    while True:
        lr_lat = torch.where(warm, config.lr_latent_warm, config.lr_latent)
        opt = torch.optim.Adam([
            {"params": [latent], "lr": 1.0},  # step rescaled per hypothesis (warm or fresh)
            {"params": [pose[0]], "lr": config.lr_translation},
            {"params": [pose[1], pose[2]], "lr": config.lr_rotation},
            {"params": [pose[3]], "lr": config.lr_log_scale},
        ])
        scores = torch.zeros(len(alive))
        steps = per_rung if rung < rungs - 1 else max(config.window, iterations - total)
        for it in range(steps):
            check_stop(should_stop)
            idx = torch.randint(0, n, (m,), generator=gen) if m < n else torch.arange(n)
            loss_k = objective(p_all[idx], s_all[idx], b_all[idx], pose, latent)
            opt.zero_grad(set_to_none=True)
            loss_k.sum().backward()
            registering = total + it < config.register_iterations
            _adam_step_scaled(opt, latent, torch.where(warm, lr_lat, 0.0) if registering
                              else lr_lat)
            with torch.no_grad():
                pose[0].clamp_(-config.max_translation, config.max_translation)
                pose[2].clamp_(-max_tilt, max_tilt)
                pose[3].clamp_(-log_range, log_range)
            if it >= steps - config.window:
                scores += loss_k.detach()
        total += steps
        rung += 1
        if on_rung is not None:
            on_rung(rung, [start_index[id(h)] for h in alive],
                    _batched_hypotheses(latent, pose, scores / config.window))
        keep_n = max(config.survivors, math.ceil(len(alive) / 2))
        if rung >= rungs or len(alive) <= config.survivors:
            break
        order = torch.argsort(ranked(scores, pose, latent))[:keep_n]
        alive = [alive[i] for i in order.tolist()]
        warm = warm[order]
        anchor = anchor[order]
        with torch.no_grad():
            latent = latent[order].clone()
            pose = [t[order].clone() for t in pose]
            if rematch is not None and rung <= config.rematch_rungs:
                codes = torch.stack([c.float() for c in rematch(_batched_hypotheses(latent,
                                                                                    pose))])
                fresh = torch.zeros_like(warm)  # fresh codes: the fresh step size
                if config.rematch_compete:
                    alive = alive + alive
                    latent = torch.cat([latent, codes])
                    pose = [torch.cat([t, t]) for t in pose]
                    warm = torch.cat([warm, fresh])
                    anchor = torch.cat([anchor, codes])
                else:
                    latent, warm, anchor = codes, fresh, codes.clone()
        latent.requires_grad_(True)
        pose = [t.requires_grad_(True) for t in pose]

    # final loss of every survivor on all samples (a fixed subset beyond full_pass_points)
    with torch.no_grad():
        if n > fit_config.full_pass_points:
            keep = torch.randint(0, n, (fit_config.full_pass_points,), generator=gen)
            p_eval, s_eval, b_eval = p_all[keep], s_all[keep], b_all[keep]
        else:
            p_eval, s_eval, b_eval = p_all, s_all, b_all
        finals = torch.zeros(len(alive))
        for chunk in torch.arange(len(p_eval)).split(16384):
            finals += objective(p_eval[chunk], s_eval[chunk], b_eval[chunk], pose, latent,
                                with_contact=False, anchored=False) * len(chunk)
        finals = finals / len(p_eval)
        if contact is not None:
            lowest = told_sdf(contact, pose, latent).min(dim=1).values
            finals += config.contact_weight * torch.relu(lowest)
    if not torch.isfinite(finals).all():
        raise ValueError("placement fit diverged (non-finite loss)")
    order = torch.argsort(ranked(finals, pose, latent), stable=True).tolist()
    batched = _batched_hypotheses(latent, pose, finals)
    out = [batched[i] for i in order]
    return PlacementFit(out[: config.survivors], total, time.perf_counter() - t0, searched)


def box_probes(n: int, generator: torch.Generator) -> torch.Tensor:
    """(n, 3) points uniform over the object-frame box that holds every training shape
    (diagonal 1, centred: within +-0.5 per axis), with a margin: surface_measures' probes."""
    return (torch.rand(n, 3, generator=generator) - 0.5) * 1.1


def surface_measures(decoder: torch.nn.Module, latent: torch.Tensor, pose: list[torch.Tensor],
                     up: torch.Tensor, probes: torch.Tensor, touched: torch.Tensor,
                     shell: float, radius: float, bf16: bool = False,
                     chunk: int = 8) -> tuple[torch.Tensor, torch.Tensor]:
    """(K,) outer surface area of each hypothesis (the area of the convex hull of its probes
    with SDF < ``shell``, told frame units^2) and (K,) the fraction of its surface (the probes
    with |SDF| < ``shell``: each part counts by its area) farther than ``radius`` from every
    point of ``touched`` (M, 3, told frame). The hull, not the surface itself: random touches
    land on the outside, and a mug's cavity would double its surface (a solid blob 47 % too
    large then had less surface than the true hollow mug). ``probes`` (P, 3): object frame,
    uniform over a box that holds the training shapes. A hypothesis with no hull (fewer than 4
    probes inside, or all in a plane) is no shape to rank: area inf, fraction 0. ``pose``:
    delta (K, 3), yaw (K,), tilt (K, 2), log scale (K,) as in fit_placement. Forward passes
    only (K x P points)."""
    from scipy.spatial import ConvexHull, QhullError

    delta, yaw, tilt, log_s = pose
    rot = _rotation(up, yaw, tilt)
    area = torch.full((len(latent),), math.inf)
    frac = torch.zeros(len(latent))
    with torch.no_grad():
        for k in range(0, len(latent), chunk):
            lat = latent[k:k + chunk]
            q = probes[None].expand(len(lat), -1, -1)
            with decoder_autocast(bf16):
                pred = decoder(q, lat).float()
            for j in range(len(lat)):
                i = k + j
                solid = probes[pred[j] < shell]
                if len(solid) < 4:
                    continue
                sigma = torch.exp(log_s[i])
                try:
                    area[i] = float(ConvexHull(solid.double().numpy()).area) * sigma ** 2
                except QhullError:  # all in a plane: no hull
                    continue
                near = pred[j].abs() < shell
                told = delta[i] + sigma * (probes[near] @ rot[i].T)
                dist = torch.cdist(told, touched).min(dim=1).values
                frac[i] = (dist > radius).float().mean()
    return area, frac


def _batched_hypotheses(latent: torch.Tensor, pose: list[torch.Tensor],
                        losses: torch.Tensor | None = None) -> list[Hypothesis]:
    """The hypotheses of a batched fit's state: latent (K, D), pose (delta (K, 3), yaw (K,),
    tilt (K, 2), log scale (K,)), with their losses (K,) where given; warm, yaw in [0, 2 pi)."""
    latent = latent.detach()
    delta, yaw, tilt, log_s = (t.detach() for t in pose)
    return [Hypothesis(latent=latent[i].clone(), delta=delta[i].double().numpy(),
                       yaw=float(yaw[i]) % (2 * math.pi), tilt=tilt[i].double().numpy(),
                       log_scale=float(log_s[i]),
                       loss=math.inf if losses is None else float(losses[i]), warm=True)
            for i in range(len(latent))]


def _adam_step_scaled(opt: torch.optim.Adam, latent: torch.Tensor, lr: torch.Tensor) -> None:
    """One Adam step; the latent's step is multiplied per hypothesis by ``lr``.

    Adam normalises the gradient, so scaling the gradient does not scale the step: instead the
    latent group runs at lr 1 and its update is rescaled here, row by row.
    """
    before = latent.detach().clone()
    opt.step()
    with torch.no_grad():
        latent.copy_(before + (latent - before) * lr[:, None])


def yaw_spread_deg(hypotheses: list[Hypothesis], loss_ratio: float = 1.5) -> float:
    """How unsure the yaw is: the largest yaw difference (deg, on the circle) between the best
    hypothesis and any other whose loss is within ``loss_ratio`` of it; 0 when none is."""
    best = hypotheses[0]
    spread = 0.0
    for h in hypotheses[1:]:
        if h.loss <= loss_ratio * best.loss:
            d = abs((h.yaw - best.yaw + math.pi) % (2 * math.pi) - math.pi)
            spread = max(spread, math.degrees(d))
    return spread


