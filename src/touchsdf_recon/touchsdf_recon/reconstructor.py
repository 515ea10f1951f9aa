"""Touches in, mesh out: the reconstruction core shared by recon_node and reconstruct_object.

Accumulates local surface patches (world frame), maps them into the normalised object frame with the
object's placement (world = pose * (scale * normalised)), adds free-space samples along the normals,
fits the latent code of the frozen DeepSDF decoder (warm-started from the previous fit when a touch
arrives) and meshes the result with coarse-to-fine marching cubes.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch
from touchsdf_common.tactip import TacTipGeometry

from touchsdf_recon.active_touch import prior_precision
from touchsdf_recon.config_io import dataclass_from_dict
from touchsdf_recon.latent_fit import (
    FitCancelledError,
    FitConfig,
    FitResult,
    Start,
    best_codes,
    fit_latent,
    fit_latents,
    initial_latent,
)
from touchsdf_recon.meshing import (
    MeshResult,
    mesh_decoder,
    normalised_vertices,
    transform_vertices,
)
from touchsdf_recon.placement import (
    Hypothesis,
    PlacementFit,
    RungObserver,
    StartSamples,
    axis_matched_starts,
    best_starts,
    fit_placement,
    fresh_hypotheses,
    fresh_yaws,
    horizontal_axes,
    matched_codes,
    registered_offsets,
    touch_axis_centre,
)
from touchsdf_recon.recon_config import (  # noqa: F401 - re-exported: the core's config
    MODEL_NAME,
    PatchSampling,
    ReconConfig,
    SupportPrior,
    package_path,
)
from touchsdf_recon.sensor_free_space import sensor_free_samples
from touchsdf_recon.start_selection import holdout_scores

if TYPE_CHECKING:
    from touchsdf_recon.touch_suggestions import TouchSuggestion

@dataclass
class Patch:
    touch_id: int
    points: np.ndarray  # (N, 3) normalised frame
    normals: np.ndarray  # (N, 3) unit, normalised frame
    sdf: np.ndarray  # (N,) normalised units (0 on the surface)
    # where the sensor stood at the touch (sensor_free_space.py), normalised frame: (F, 3)
    # points and (F,) lower bounds of the object's SDF there; none without a sensor pose
    free_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    free_bounds: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class Selection:
    """A hold-out choice among a cold start's fits (start_selection.py), for logs and tools."""

    losses: list[float]  # each candidate's fit loss, in start order
    holdout: list[float]  # its mean held-out touch loss
    chosen: int
    time_s: float
    latents: list[torch.Tensor] = field(default_factory=list)  # each candidate's fitted code

    @property
    def by_loss(self) -> int:
        """The candidate the fit loss would have kept."""
        return int(np.argmin(self.losses))


@dataclass
class Fit:
    """One fit's outcome, with what it took."""

    result: FitResult
    num_touches: int
    touch_ids: list[int]
    num_samples: int


class Reconstructor:
    """Patch accumulator + latent fit + meshing for one object placement."""

    def __init__(self, config: ReconConfig | None = None) -> None:
        from touchsdf_recon.decoder import freeze_for_inference
        from touchsdf_recon.model_io import load_decoder, load_latents

        self.config = config or ReconConfig.from_yaml()
        torch.set_num_threads(self.config.num_threads)
        model_dir = self.config.resolved_model_dir()
        decoder, self.card = load_decoder(model_dir)
        self.decoder = freeze_for_inference(decoder)
        self.fit_config = dataclass_from_dict(
            FitConfig, {**(self.card.get("latent_fit") or {}), **self.config.fit_overrides},
            f"{model_dir}/card.json:latent_fit + overrides")
        latents, self.training_object_ids = load_latents(model_dir)
        self.training_latents = latents
        self.mean_latent = latents.mean(dim=0)
        self._rng = np.random.default_rng(self.config.patches.seed)
        self.pose = np.eye(4)
        self.scale = 1.0
        self.patches: dict[int, Patch] = {}
        self.latent: torch.Tensor | None = None
        self.last_fit: Fit | None = None
        # placement estimate (mode estimate): hypotheses of the last fit, best first, and the
        # touch count of the last yaw search
        self.hypotheses: list[Hypothesis] = []
        self.searched_at = 0
        self.last_placement_fit: PlacementFit | None = None
        # diagnostics (tools/placement_search_dev.py rungs): sees each search's rungs
        self.on_placement_rung: RungObserver | None = None
        self._prior_precision: torch.Tensor | None = None
        self._code_axes: np.ndarray | None = None  # code_axes(), on first use
        self.sensor = TacTipGeometry.from_yaml(self.config.sensor_config or None)
        self.cold_at = 0  # touch count of the last fit from the mean code (cold_restarts)
        self.last_selection: Selection | None = None  # the last fit's hold-out choice, if any
        # the other fits of the last multi-start fit (not the one kept): active touch's
        # committee (active_touch.committee_information)
        self.committee: list[torch.Tensor] = []
        self._pending: list[Start] = []  # starts fit_first left for fit_pending
        self._pending_samples: tuple = ()  # and the samples fit_first fitted (same for both)
        # set by request_stop(): the running fit raises FitCancelledError at its next iteration
        self.stop_requested = threading.Event()

    def request_stop(self) -> None:
        """End the running fit (and refuse new ones) at the next iteration: FitCancelledError.

        For a node shutting down: its worker would otherwise finish a fit that can take a
        minute on a CPU without bf16 units. Patches and the last fit are kept as they were.
        """
        self.stop_requested.set()

    @contextmanager
    def _cancellable(self) -> Iterator[None]:
        """A fit that is cancelled leaves the fit state (cold start and search counts, pending
        starts) as it found it, so that the next fit decides as if it had not begun."""
        saved = (self.cold_at, self.searched_at, self._pending, self._pending_samples)
        try:
            yield
        except FitCancelledError:
            self.cold_at, self.searched_at, self._pending, self._pending_samples = saved
            raise

    @property
    def estimating(self) -> bool:
        return self.config.placement.mode == "estimate"

    # ------------------------------------------------------------------------------ state
    def set_object(self, pose: np.ndarray, scale: float) -> None:
        """Placement of the normalised frame in the world; clears patches and the fit."""
        if not scale > 0:
            raise ValueError(f"object scale must be > 0, got {scale}")
        self.pose, self.scale = np.asarray(pose, dtype=np.float64), float(scale)
        self.reset()

    def reset(self) -> None:
        self.patches.clear()
        self.latent, self.last_fit, self.cold_at = None, None, 0
        self.committee = []
        self._pending, self._pending_samples = [], ()
        self.hypotheses, self.searched_at, self.last_placement_fit = [], 0, None

    def up_normalised(self) -> np.ndarray:
        """The table normal (world +z) in the told normalised frame."""
        return self.pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])

    def placement(self, hypothesis: Hypothesis | None = None) -> tuple[np.ndarray, float]:
        """(4x4 pose, scale m) of the object frame in the world: the told placement, or with
        ``placement: estimate`` the best hypothesis of the last fit (or ``hypothesis``)
        composed with it."""
        if not (self.estimating and (self.hypotheses or hypothesis is not None)):
            return self.pose.copy(), self.scale
        best = self.hypotheses[0] if hypothesis is None else hypothesis
        rel = best.matrix(self.up_normalised())  # object -> told frame
        sigma = float(np.exp(best.log_scale))
        pose = np.eye(4)
        pose[:3, :3] = self.pose[:3, :3] @ (rel[:3, :3] / sigma)
        pose[:3, 3] = self.pose[:3, 3] + self.scale * self.pose[:3, :3] @ rel[:3, 3]
        return pose, self.scale * sigma

    @property
    def touch_ids(self) -> list[int]:
        return sorted(self.patches)

    def to_normalised(self, points_world: np.ndarray) -> np.ndarray:
        return normalised_vertices(points_world, self.pose, self.scale)

    def add_patch(self, touch_id: int, points_world: np.ndarray, normals_world: np.ndarray,
                  sdf_world: np.ndarray | None = None,
                  sensor_pose_world: np.ndarray | None = None) -> int:
        """Store one touch's patch; returns points kept. ValueError when it cannot be the object.
        ``sensor_pose_world`` (4x4, the sensor frame at the touch) adds the free space the
        sensor stood in (config sensor_free_space)."""
        if touch_id in self.patches:
            raise ValueError(f"touch {touch_id} is already in the session")
        pts = self.to_normalised(points_world)
        nrm = np.asarray(normals_world, dtype=np.float64) @ self.pose[:3, :3]
        sdf = (np.zeros(len(pts)) if sdf_world is None
               else np.asarray(sdf_world, dtype=np.float64) / self.scale)
        if len(pts) == 0:
            raise ValueError(f"touch {touch_id} has no points")
        cfg = self.config.patches
        outside = np.abs(pts).max(axis=1) > cfg.box_half_extent
        if outside.mean() > cfg.max_outside_fraction:
            raise ValueError(
                f"touch {touch_id}: {outside.mean():.0%} of its points lie outside the object's "
                f"normalised box [-{cfg.box_half_extent}, {cfg.box_half_extent}]^3 (wrong object "
                "pose or scale?)")
        keep = ~outside
        pts, nrm, sdf = pts[keep], nrm[keep], sdf[keep]
        surface = np.flatnonzero(sdf == 0)
        if len(surface) > cfg.max_points_per_patch:
            chosen = self._rng.choice(surface, cfg.max_points_per_patch, replace=False)
            pts_keep = np.concatenate([chosen, np.flatnonzero(sdf != 0)])
            pts, nrm, sdf = pts[pts_keep], nrm[pts_keep], sdf[pts_keep]
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        free_points, free_bounds = self._sensor_free_space(touch_id, sensor_pose_world)
        self.patches[touch_id] = Patch(touch_id, pts, nrm, sdf, free_points, free_bounds)
        return len(pts)

    def _sensor_free_space(self, touch_id: int, sensor_pose_world: np.ndarray | None
                           ) -> tuple[np.ndarray, np.ndarray]:
        """The touch's sensor free-space samples in the normalised frame (inside the box), or
        none (off, or no pose). Seeded by the touch id: the same samples at every fit."""
        cfg = self.config.sensor_free_space
        if not cfg.enabled or sensor_pose_world is None or cfg.samples_per_touch == 0:
            return np.zeros((0, 3)), np.zeros(0)
        pose = np.asarray(sensor_pose_world, dtype=np.float64)
        if pose.shape != (4, 4) or not np.isfinite(pose).all():
            raise ValueError(f"touch {touch_id}: the sensor pose must be a finite 4x4 matrix, "
                             f"got shape {pose.shape}")
        local, bound_m = sensor_free_samples(self.sensor, cfg,
                                             np.random.default_rng([cfg.seed, touch_id]))
        pts = self.to_normalised(local @ pose[:3, :3].T + pose[:3, 3])
        inside = np.abs(pts).max(axis=1) <= self.config.patches.box_half_extent
        return pts[inside], bound_m[inside] / self.scale

    def restore_patch(self, patch: Patch) -> None:
        """Put back a patch that add_patch produced earlier (a session store's), unchanged."""
        if patch.touch_id in self.patches:
            raise ValueError(f"touch {patch.touch_id} is already in the session")
        self.patches[patch.touch_id] = patch

    def table_level(self) -> float:
        """The table plane in the told normalised frame: up . p = level."""
        return (self.config.support.table_z_m - self.pose[2, 3]) / self.scale

    def contact_points(self) -> np.ndarray:
        """Points just above the table (1 mm) over the told footprint, told normalised frame:
        where an object standing there must touch it (``placement: estimate``)."""
        up, level = self.up_normalised(), self.table_level()
        a, b = horizontal_axes(up)
        cfg = self.config.placement
        count = cfg.contact_samples
        rng = np.random.default_rng(cfg.seed)
        r = cfg.contact_radius * np.sqrt(rng.uniform(0, 1, count))
        phi = rng.uniform(0, 2 * np.pi, count)
        centre = (level + 0.001 / self.scale) * up
        return centre + (r * np.cos(phi))[:, None] * a + (r * np.sin(phi))[:, None] * b

    def support_samples(self, table: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Lower-bound samples of SupportPrior: (points (K, 3), lower bounds (K,)), normalised.
        ``table`` overrides SupportPrior.table (an estimated placement always stands on it)."""
        cfg = self.config.support
        planes = []
        up = self.up_normalised()
        level = self.table_level()
        if cfg.table if table is None else table:
            planes.append((-up, -level))  # below the table: (-up) . p > -level
        if cfg.mirrored_top and not self.estimating:  # needs the true bbox centre
            planes.append((up, -level))  # above the mirrored plane: up . p > -level
        if not planes or cfg.samples == 0:
            return np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
        rng = np.random.default_rng(cfg.seed)
        points, bounds = [], []
        for normal, offset in planes:  # points p with normal . p = offset + d, d in (0, band]
            k = cfg.samples // len(planes)
            p = rng.uniform(-1.0, 1.0, size=(k, 3))
            d = rng.uniform(0.0, cfg.band, size=k)
            p += (offset + d - p @ normal)[:, None] * normal
            inside = np.abs(p).max(axis=1) <= self.config.patches.box_half_extent
            points.append(p[inside])
            bounds.append(d[inside])
        return (np.concatenate(points).astype(np.float32),
                np.concatenate(bounds).astype(np.float32))

    def patch_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every stored patch's points, normals and SDFs, concatenated (normalised frame)."""
        patches = self.patches.values()
        return (np.concatenate([p.points for p in patches]),
                np.concatenate([p.normals for p in patches]),
                np.concatenate([p.sdf for p in patches]))

    def fit_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """All stored points plus the configured along-normal offsets, with target SDFs."""
        pts, nrm, sdf = self.patch_arrays()
        surface = sdf == 0
        extra_p = [pts + eps * nrm for eps in self.config.patches.offsets]
        extra_s = [sdf + eps for eps in self.config.patches.offsets]
        # offsets only from surface points: given off-surface samples already carry their own
        extra_p = [e[surface] for e in extra_p]
        extra_s = [e[surface] for e in extra_s]
        return (np.concatenate([pts, *extra_p]).astype(np.float32),
                np.concatenate([sdf, *extra_s]).astype(np.float32))

    def all_samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """What a fit fits: (points, target SDFs, lower-bound mask or None), told frame: the
        patches with their offsets, then the support prior's free space and the sensors'."""
        return self.samples_with_touches()[:3]

    def samples_with_touches(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None,
                                            np.ndarray]:
        """all_samples() and each sample's touch id (-1: the support prior's free space), the
        folds of hold-out start selection."""
        points, sdf = self.fit_samples()
        patches = list(self.patches.values())
        ids = np.concatenate([np.full(len(p.points), p.touch_id) for p in patches])
        surface = np.concatenate([p.sdf == 0 for p in patches])  # offsets: as fit_samples
        touches = [ids, *([ids[surface]] * len(self.config.patches.offsets))]
        on_table = self.estimating and self.config.placement.on_table
        free_p, free_d = self.support_samples(table=True if on_table else None)
        touches += [np.full(len(free_p), -1), *(np.full(len(p.free_points), p.touch_id)
                                                 for p in patches)]
        free_p = np.concatenate([free_p, *(p.free_points for p in patches)]).astype(np.float32)
        free_d = np.concatenate([free_d, *(p.free_bounds for p in patches)]).astype(np.float32)
        bound = None  # lower-bound samples only when there are some
        if len(free_p):
            bound = np.concatenate([np.zeros(len(points), bool), np.ones(len(free_p), bool)])
            points, sdf = np.concatenate([points, free_p]), np.concatenate([sdf, free_d])
        return points, sdf, bound, np.concatenate(touches)

    # ------------------------------------------------------------------------------ fitting
    def fit(self, warm_start: bool = True) -> Fit:
        """Fit the latent to every stored patch: warm from the last fit unless told otherwise,
        plus the cold starts that are due, all in one batch; the lowest loss wins.
        Raises FitCancelledError after request_stop()."""
        with self._cancellable():
            points, sdf, bound = self._fit_inputs()
            if self.estimating:
                return self._fit_placement(points, sdf, bound, warm_start)
            starts = self._starts(points, sdf, warm_start)
            if len(starts) == 1:  # one start: exactly the single fit
                return self._keep(self._fit_one(starts[0], points, sdf, bound), len(points))
            # several: one batched fit, each start with its own recipe and schedule
            fits = fit_latents(self.decoder, points, sdf, starts, self.fit_config,
                               lower_bound=bound, should_stop=self.stop_requested.is_set)
            chosen = self._choose(fits, points, sdf, bound)
            self.committee = [f.latent for i, f in enumerate(fits) if i != chosen]
            return self._keep(self._timed(fits[chosen]), len(points))

    def fit_first(self, warm_start: bool = True) -> Fit:
        """The first start of fit() alone (the warm one, else the mean code), leaving the others
        to fit_pending(): a live graph publishes this one before the restarts that are due. The
        two together give fit()'s result (to float rounding: tests/test_cold_restarts.py)."""
        with self._cancellable():
            points, sdf, bound = self._fit_inputs()
            if self.estimating:
                return self._fit_placement(points, sdf, bound, warm_start)
            first, *pending = self._starts(points, sdf, warm_start)
            fit = self._keep(self._fit_one(first, points, sdf, bound), len(points))
            # fit_pending's losses compare on these samples
            self._pending, self._pending_samples = pending, (points, sdf, bound)
            return fit

    def _fit_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        if not self.patches:
            raise ValueError("no touches to fit")
        self._pending, self._pending_samples = [], ()
        self.last_selection = None  # set again if this fit's choice goes by hold-out
        return self.all_samples()

    def _starts(self, points: np.ndarray, sdf: np.ndarray, warm_start: bool) -> list[Start]:
        """This fit's starts: warm from the last latent, and at a cold start (the first fit, or
        the touch count doubled since the last: cold_restarts) the mean code and the training
        codes that best explain the samples."""
        init = self.latent if (warm_start and self.latent is not None) else None
        n = len(self.patches)
        starts = [] if init is None else [Start(init, warm=True)]
        if init is None or (self.config.cold_restarts and n >= 2 * self.cold_at):
            self.cold_at = n
            cold = initial_latent(self.fit_config, self.mean_latent.numel(), self.mean_latent)
            starts.append(Start(cold, warm=False))
            starts += [Start(code, warm=True) for code in
                       self.best_training_codes(points, sdf, self.config.training_code_starts)]
        return starts

    def _fit_one(self, start: Start, points: np.ndarray, sdf: np.ndarray,
                 bound: np.ndarray | None) -> FitResult:
        return fit_latent(self.decoder, points, sdf, self.fit_config,
                          mean_latent=self.mean_latent,
                          init_latent=start.latent if start.warm else None, lower_bound=bound,
                          should_stop=self.stop_requested.is_set)

    def restarts_pending(self) -> bool:
        """Whether fit_first left starts (cold restarts, training codes) for fit_pending."""
        return bool(self._pending)

    def fit_pending(self) -> Fit | None:
        """The starts fit_first left, in one batch, against its result: the new Fit if one of
        them reached a lower loss, else None (the first start's fit stands). Dropped when patches
        came in since fit_first (the losses would not compare; the next fit decides again)."""
        with self._cancellable():
            starts, samples = self._pending, self._pending_samples
            self._pending, self._pending_samples = [], ()
            if (not starts or self.last_fit is None
                    or self.last_fit.num_touches != len(self.patches)):
                return None
            points, sdf, bound = samples
            fits = fit_latents(self.decoder, points, sdf, starts, self.fit_config,
                               lower_bound=bound, should_stop=self.stop_requested.is_set)
            everyone = [self.last_fit.result, *fits]
            chosen = self._choose(everyone, points, sdf, bound)
            self.committee = [f.latent for i, f in enumerate(everyone) if i != chosen]
            if chosen == 0:  # the first start's fit stands
                return None
            return self._keep(self._timed(fits[chosen - 1]), len(points))

    def _timed(self, result: FitResult) -> FitResult:
        """The chosen fit, its time_s including the hold-out choice's (when one ran)."""
        if self.last_selection is None:
            return result
        return dataclasses.replace(result, time_s=result.time_s + self.last_selection.time_s)

    def _choose(self, fits: list[FitResult], points: np.ndarray, sdf: np.ndarray,
                bound: np.ndarray | None) -> int:
        """Index of the fit to keep among a cold start's (start_selection): the lowest loss
        (ties: the earlier start), or the lowest held-out touch loss. Records the scores."""
        losses = [f.loss for f in fits]
        selection = self.config.start_selection
        if not selection.applies(len(self.patches), len(fits)):
            return int(np.argmin(losses))
        t0 = time.perf_counter()
        touches = self.samples_with_touches()[3]
        scores = holdout_scores(self.decoder, [f.latent for f in fits], points, sdf, bound,
                                touches, selection, self.fit_config,
                                should_stop=self.stop_requested.is_set)
        chosen = int(np.argmin(scores))
        self.last_selection = Selection(losses, scores.tolist(), chosen,
                                        time.perf_counter() - t0, [f.latent for f in fits])
        return chosen

    def _keep(self, result: FitResult, num_samples: int) -> Fit:
        self.latent = result.latent
        self.last_fit = Fit(result, len(self.patches), self.touch_ids, num_samples)
        return self.last_fit

    def _fit_placement(self, points: np.ndarray, sdf: np.ndarray, bound: np.ndarray | None,
                       warm_start: bool) -> Fit:
        """``placement: estimate``: the last fit's survivors (warm) and, when the touch count
        has doubled since the last search, fresh yaw x size hypotheses, each yaw from the
        training code that best explains the samples turned to it (placement.code_starts),
        each standing on the table at its size and at the best offset of a grid along it
        (placement.offset_steps). Code and offset are scored by forward passes only. After a
        search its survivors are polished (placement.polish_iterations) in the same fit.
        (training_code_starts and the support prior's mirrored top apply to known placements
        only: the first needs a placement of its own, the second the true box centre.)"""
        cfg = self.config.placement
        n = len(self.patches)
        t0 = time.perf_counter()
        starts = list(self.hypotheses) if warm_start else []
        rematch = None
        if not starts or n >= 2 * self.searched_at:
            samples = StartSamples.pick(points, sdf, self.up_normalised(), cfg.code_points,
                                        bound, cfg.seed)
            centre = None  # the touched walls' axis along the table (offset_centre)
            if cfg.offset_centre != "told":
                centre = touch_axis_centre(*self.patch_arrays()[:2], self.up_normalised())
                if centre is not None:  # as far as a fit may move (registered_offsets clips too)
                    centre = np.clip(centre, -cfg.max_translation, cfg.max_translation)
            if cfg.offset_centre == "shape_axis" and centre is not None:
                # every yaw x size start with its own code, its own axis on the touched one
                fresh = axis_matched_starts(
                    self.decoder, self.training_latents, self.code_axes(), samples,
                    fresh_hypotheses(cfg, self.mean_latent), centre, self.table_level(),
                    self.fit_config)
                grid_centre = None  # the grid around each start's own place
            else:
                yaw_latents = None
                if cfg.code_starts == "matched":  # one code per yaw, scored at the told size
                    # (and at the touched walls' axis, where the grid will be centred)
                    at_told = [Hypothesis(self.mean_latent, yaw=yaw,
                                          delta=np.zeros(3) if centre is None else centre)
                               for yaw in fresh_yaws(cfg)]
                    yaw_latents = matched_codes(self.decoder, self.training_latents, samples,
                                                at_told, self.fit_config)
                fresh = fresh_hypotheses(cfg, self.mean_latent, yaw_latents)
                grid_centre = centre
            if cfg.told_code_starts > 0:  # the known placement's starts, at the told one
                codes = [self.mean_latent, *self.best_training_codes(points, sdf,
                                                                     cfg.told_code_starts)]
                fresh += [Hypothesis(code.detach().float().clone()) for code in codes]
            if cfg.offset_steps > 1 or centre is not None:  # 1: all at the told centre
                fresh = registered_offsets(self.decoder, samples, fresh, self.table_level(),
                                           cfg, self.fit_config, grid_centre)
            fresh = best_starts(self.decoder, samples, fresh, cfg.fresh_keep, self.fit_config,
                                cfg.fresh_keep_per_yaw)
            starts += fresh
            self.searched_at = n
            if cfg.rematch_rungs:
                def rematch(reached: list[Hypothesis], samples=samples) -> list[torch.Tensor]:
                    return matched_codes(self.decoder, self.training_latents, samples, reached,
                                         self.fit_config)
        contact = self.contact_points() if cfg.on_table and cfg.contact_weight > 0 else None
        stop = self.stop_requested.is_set
        pfit = fit_placement(self.decoder, points, sdf, self.up_normalised(), starts, cfg,
                             self.fit_config, lower_bound=bound, contact_points=contact,
                             should_stop=stop, rematch=rematch,
                             on_rung=self.on_placement_rung)
        if pfit.searched and cfg.polish_iterations > 0:  # the survivors, warm, a while longer
            polished = fit_placement(self.decoder, points, sdf, self.up_normalised(),
                                     pfit.hypotheses, cfg, self.fit_config,
                                     iterations=cfg.polish_iterations, lower_bound=bound,
                                     contact_points=contact, should_stop=stop)
            pfit = dataclasses.replace(polished, iterations=pfit.iterations + polished.iterations,
                                       time_s=pfit.time_s + polished.time_s, searched=True)
        self.hypotheses, self.last_placement_fit = pfit.hypotheses, pfit
        best = pfit.best
        self.latent = best.latent
        result = FitResult(latent=best.latent, loss=best.loss, iterations=pfit.iterations,
                           time_s=time.perf_counter() - t0, converged=False)  # with the scoring
        self.last_fit = Fit(result, n, self.touch_ids, len(points))
        return self.last_fit

    def code_axes(self) -> np.ndarray:
        """(C, 3) every training code's body axis, object frame (shape_axes.py): computed
        once per model (about 2 minutes on 2 cores) and cached on disk."""
        if self._code_axes is None:
            from touchsdf_recon.shape_axes import cached_code_axes

            self._code_axes = cached_code_axes(self.decoder, self.training_latents)
        return self._code_axes

    def best_training_codes(self, points: np.ndarray, sdf: np.ndarray, k: int,
                            subset: int = 1024) -> list[torch.Tensor]:
        """The ``k`` training codes that best explain the samples (latent_fit.best_codes)."""
        return best_codes(self.decoder, self.training_latents, points, sdf, k, self.fit_config,
                          subset, self.config.patches.seed)

    def mesh(self, resolution: int | None = None, final: bool = False) -> MeshResult:
        """Mesh of the current latent in the normalised frame (live or final settings)."""
        if self.latent is None:
            raise ValueError("nothing fitted yet")
        config = self.config.final_meshing if final else self.config.live_meshing
        if resolution:
            config = dataclasses.replace(config, resolution=int(resolution),
                                         coarse_resolution=min(config.coarse_resolution,
                                                               int(resolution)))
        return mesh_decoder(self.decoder, self.latent, config)

    # ------------------------------------------------------------------------------ active touch
    def suggest_touches(self, count: int = 8) -> TouchSuggestion:
        """The ``count`` most informative next touches on the current fit, world frame
        (touch_suggestions.suggest_touches). ValueError before the first fit."""
        from touchsdf_recon.touch_suggestions import suggest_touches

        return suggest_touches(self, count)

    def prior_precision(self) -> torch.Tensor:
        """Precision of the training codes (the code prior of active touch), computed once."""
        if self._prior_precision is None:
            self._prior_precision = prior_precision(self.training_latents,
                                                    self.config.active_touch.prior_shrinkage)
        return self._prior_precision

    def to_world_told(self, points: np.ndarray) -> np.ndarray:
        """Told-frame points (what patches are stored in) in the world."""
        return transform_vertices(points, self.pose, self.scale)

    def to_world(self, vertices: np.ndarray) -> np.ndarray:
        """Object-frame vertices (a mesh of the latent) in the world, at the placement in use."""
        if not len(vertices):
            return vertices
        pose, scale = self.placement()
        return transform_vertices(vertices, pose, scale)
