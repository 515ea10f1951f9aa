"""Test-time optimisation (TouchSDF appendix E): fit only the latent code of a frozen decoder.

Given points in the normalised object frame and their target signed distances (0 on the
touched surface, +-offsets along the surface normals), minimise

    clamped L1 (clamp delta) of decoder(points, z) vs targets  +  reg_weight * ||z||^2

with Adam over z alone. The paper's recipe is lr 5e-4 and at most 1000 iterations; on a CPU
the fit is kept fast by bf16 autocast, a random subset of points per iteration, a shared
latent code (the decoder multiplies it once, not once per point) and early stopping once the
windowed loss stops falling. A warm start from the previous fit (one more touch) converges in
far fewer iterations, so it has its own iteration cap.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch

from .losses import bounded_clamped_l1, clamped_l1, latent_regulariser
from .precision import Bf16Setting, check_bf16, decoder_autocast, use_bf16


@dataclass(frozen=True)
class FitConfig:
    """Latent fit recipe (loss in normalised frame units)."""

    lr: float = 5e-4  # Adam learning rate on the latent code
    max_iterations: int = 1000  # cold start (mean or random initial latent)
    max_iterations_warm: int = 1000  # warm start from a given latent
    lr_warm: float | None = None  # warm-start learning rate (near the optimum); None = lr
    clamp: float = 0.1  # clamped L1 delta (as in training)
    reg_weight: float = 1e-4  # weight of ||z||^2 (DeepSDF's code_reg_lambda)
    init: str = "mean"  # "mean" (mean training latent) or "random" (N(0, init_std^2))
    init_std: float = 0.01
    scheduler: str = "plateau"  # "plateau" (ReduceLROnPlateau on the windowed loss) or "none"
    lr_factor: float = 0.5  # plateau: multiply lr by this ...
    lr_patience: int = 5  # ... after this many windows without improvement
    points_per_iteration: int = 0  # random subset per iteration; 0 = all points
    # Long sessions (thousands of touches, millions of samples): above this many samples the
    # per-iteration subsets are drawn with replacement (O(subset) instead of randperm's O(n),
    # 110 ms per iteration at 4.5M samples) and the final loss is measured on a fixed random
    # subset of this size, so a fit's cost stops growing with the touch count.
    full_pass_points: int = 262144
    bf16: Bf16Setting = "auto"  # bfloat16 autocast of the decoder: true, false, or auto =
    # where the CPU has bf16 matrix units (precision.py; float32 is faster elsewhere)
    window: int = 20  # iterations per loss window (early stop and scheduler)
    tol: float = 0.0  # stop when the windowed loss falls by less than tol (relative); 0 = off
    min_iterations: int = 0  # never stop earlier than this
    # a cold start (mean or random code) never stops earlier than this either: from far off the
    # windowed loss of random subsets stalls for a window long before the fit has converged
    # (the shipped recipe stops cold starts at ~100 iterations); 300 measured in session 24 and
    # not better on the means, the early stop acting as a regulariser (results.md, "Cold starts
    # that stop too early"), so 0 (off) by default
    min_iterations_cold: int = 0
    seed: int = 0  # point subsets and random init

    def __post_init__(self) -> None:
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.lr_warm is not None and not self.lr_warm > 0:
            raise ValueError(f"lr_warm must be > 0 or null, got {self.lr_warm}")
        if self.max_iterations < 1 or self.max_iterations_warm < 1:
            raise ValueError("max_iterations and max_iterations_warm must be >= 1")
        if not self.clamp > 0:
            raise ValueError(f"clamp must be > 0, got {self.clamp}")
        if self.reg_weight < 0:
            raise ValueError(f"reg_weight must be >= 0, got {self.reg_weight}")
        if self.init not in ("mean", "random"):
            raise ValueError(f"init must be 'mean' or 'random', got {self.init!r}")
        if self.scheduler not in ("plateau", "none"):
            raise ValueError(f"scheduler must be 'plateau' or 'none', got {self.scheduler!r}")
        if not 0 < self.lr_factor < 1 or self.lr_patience < 0:
            raise ValueError("lr_factor must be in (0, 1) and lr_patience >= 0")
        if self.full_pass_points < 1:
            raise ValueError(f"full_pass_points must be >= 1, got {self.full_pass_points}")
        check_bf16(self.bf16, "latent_fit bf16")
        if self.min_iterations < 0 or self.min_iterations_cold < 0:
            raise ValueError("min_iterations and min_iterations_cold must be >= 0")
        if self.points_per_iteration < 0 or self.window < 1 or self.tol < 0:
            raise ValueError("points_per_iteration >= 0, window >= 1 and tol >= 0 required")


class FitCancelledError(RuntimeError):
    """A fit's ``should_stop`` said stop (the node is shutting down): no result, nothing kept.

    A fit on a CPU without bf16 units can run a minute; a node asked to exit waits for its
    worker, so the fit loops check ``should_stop`` once per iteration instead of finishing.
    """


StopCheck = Callable[[], bool] | None  # a fit's cancellation test, called once per iteration


def check_stop(should_stop: StopCheck) -> None:
    """Raise :class:`FitCancelledError` when ``should_stop`` says so (None: never)."""
    if should_stop is not None and should_stop():
        raise FitCancelledError("fit cancelled")


@dataclass
class FitResult:
    """Outcome of one latent fit."""

    latent: torch.Tensor  # (latent_size,) float32
    loss: float  # final objective on all points (clamped L1 + regulariser; a subset of
    # full_pass_points when there are more)
    iterations: int
    time_s: float
    loss_history: list[float] = field(default_factory=list)  # per-iteration objective
    converged: bool = False  # stopped early by the tolerance test


def initial_latent(
    config: FitConfig, latent_size: int, mean_latent: torch.Tensor | None
) -> torch.Tensor:
    """Starting code of a cold fit: the mean training latent, or N(0, init_std^2)."""
    if config.init == "mean":
        if mean_latent is None:
            raise ValueError("init 'mean' needs the mean training latent (mean_latent)")
        z = mean_latent.detach().float().reshape(-1).clone()
        if z.shape[0] != latent_size:
            raise ValueError(f"mean_latent has {z.shape[0]} values, decoder expects {latent_size}")
        return z
    gen = torch.Generator().manual_seed(config.seed)
    return torch.randn(latent_size, generator=gen) * config.init_std


def _check_inputs(points: np.ndarray | torch.Tensor, sdf: np.ndarray | torch.Tensor,
                  lower_bound: np.ndarray | torch.Tensor | None = None):
    """(points (N, 3), sdf (N,), lower-bound mask (N,) or None when none is set), checked."""
    p = torch.as_tensor(np.asarray(points, dtype=np.float32))
    s = torch.as_tensor(np.asarray(sdf, dtype=np.float32))
    if p.dim() != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f"points must have shape (N, 3) with N >= 1, got {tuple(p.shape)}")
    if s.shape != (len(p),):
        raise ValueError(f"sdf must have shape ({len(p)},), got {tuple(s.shape)}")
    if not (torch.isfinite(p).all() and torch.isfinite(s).all()):
        raise ValueError("points or sdf contain NaN or inf")
    b = None
    if lower_bound is not None:
        b = torch.as_tensor(np.asarray(lower_bound, dtype=bool))
        if b.shape != (len(p),):
            raise ValueError(f"lower_bound must have shape ({len(p)},), got {tuple(b.shape)}")
        if not bool(b.any()):
            b = None
    return p.contiguous(), s.contiguous(), b


@contextmanager
def _frozen(decoder: torch.nn.Module):
    """The decoder in eval mode without weight gradients, restored afterwards."""
    was_training = decoder.training
    grad_flags = [p.requires_grad for p in decoder.parameters()]
    decoder.eval()
    for p in decoder.parameters():
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, flag in zip(decoder.parameters(), grad_flags, strict=True):
            p.requires_grad_(flag)
        decoder.train(was_training)


def _subset(p_all, s_all, b_all, k: int, config: FitConfig, gen: torch.Generator):
    """This iteration's samples: a random subset of k (all when k covers them)."""
    n = len(p_all)
    if k >= n:
        return p_all, s_all, b_all
    idx = (torch.randperm(n, generator=gen)[:k] if n <= config.full_pass_points
           else torch.randint(0, n, (k,), generator=gen))
    return p_all[idx], s_all[idx], None if b_all is None else b_all[idx]


def _final_losses(decoder, latents: list[torch.Tensor], p_all, s_all, b_all, config: FitConfig,
                  gen: torch.Generator) -> list[float]:
    """The objective of each code on all samples (a fixed random subset of full_pass_points
    when there are more)."""
    if len(p_all) > config.full_pass_points:
        keep = torch.randint(0, len(p_all), (config.full_pass_points,), generator=gen)
        p_all, s_all = p_all[keep], s_all[keep]
        b_all = None if b_all is None else b_all[keep]
    data = data_losses(decoder, latents, p_all, s_all, b_all, config)
    with torch.no_grad():
        finals = [d + float(latent_regulariser(z, config.reg_weight))
                  for d, z in zip(data, latents, strict=True)]
    for final in finals:
        if not math.isfinite(final):
            raise ValueError("latent fit diverged (non-finite loss)")
    return finals


def data_losses(decoder, latents: list[torch.Tensor], points: np.ndarray | torch.Tensor,
                sdf: np.ndarray | torch.Tensor, bound: np.ndarray | torch.Tensor | None,
                config: FitConfig) -> list[float]:
    """Each code's clamped L1 on all the given samples (lower bounds one-sided; a mask with no
    bound set is none), without the regulariser: the fit's data term, also what scores a code
    on samples it was not fitted to (start_selection.py, touch_suggestions.committee_members)."""
    points, sdf = torch.as_tensor(points), torch.as_tensor(sdf)
    if bound is not None:
        bound = torch.as_tensor(bound)
        bound = bound if bool(bound.any()) else None
    losses = []
    with torch.no_grad(), decoder_autocast(config.bf16):
        for z in latents:
            pred = torch.cat([decoder(c, z) for c in points.split(16384)])
            losses.append(float(_fit_loss(pred, sdf, bound, config.clamp)))
    return losses


def _fit_loss(pred: torch.Tensor, target: torch.Tensor, bound: torch.Tensor | None,
              delta: float) -> torch.Tensor:
    """Clamped L1; where ``bound`` is set the target is a lower bound (one-sided hinge)."""
    if bound is None:
        return clamped_l1(pred, target, delta)
    return bounded_clamped_l1(pred, target, bound, delta)


def _min_iterations(config: FitConfig, warm: bool) -> int:
    """Iterations before the tolerance test may stop a fit (warm or cold start)."""
    return config.min_iterations if warm else max(config.min_iterations,
                                                  config.min_iterations_cold)


def fit_latent(
    decoder: torch.nn.Module,
    points: np.ndarray | torch.Tensor,
    sdf: np.ndarray | torch.Tensor,
    config: FitConfig | None = None,
    mean_latent: torch.Tensor | None = None,
    init_latent: torch.Tensor | None = None,
    lower_bound: np.ndarray | torch.Tensor | None = None,
    should_stop: StopCheck = None,
) -> FitResult:
    """Optimise a latent code so that decoder(points, z) ~ sdf; decoder weights stay frozen.

    ``init_latent`` warm-starts (with ``lr_warm`` and ``max_iterations_warm``); otherwise the
    start is chosen by ``config.init``. ``lower_bound`` (N,) bool marks samples whose target is
    only a lower bound of the SDF (free space known to reach at least that far, e.g. below the
    table): they cost nothing while the prediction is at or above it. ``should_stop`` is
    asked once per iteration; True raises :class:`FitCancelledError`. Respects
    ``torch.get_num_threads()``.
    """
    config = config or FitConfig()
    t0 = time.perf_counter()
    p_all, s_all, b_all = _check_inputs(points, sdf, lower_bound)
    latent_size = decoder.config.latent_size
    if init_latent is not None:
        z0 = init_latent.detach().float().reshape(-1).clone()
        if z0.shape[0] != latent_size:
            raise ValueError(f"init_latent has {z0.shape[0]} values, decoder expects {latent_size}")
        max_it = config.max_iterations_warm
        lr = config.lr_warm if config.lr_warm is not None else config.lr
    else:
        z0 = initial_latent(config, latent_size, mean_latent)
        max_it = config.max_iterations
        lr = config.lr
    min_it = _min_iterations(config, warm=init_latent is not None)
    latent = z0.requires_grad_(True)
    opt = torch.optim.Adam([latent], lr=lr)
    sched = None
    if config.scheduler == "plateau":
        sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
            opt, factor=config.lr_factor, patience=config.lr_patience
        )
    gen = torch.Generator().manual_seed(config.seed)
    n = len(p_all)
    k = config.points_per_iteration if 0 < config.points_per_iteration < n else n
    history: list[float] = []
    converged = False
    w = config.window
    bf16 = use_bf16(config.bf16)  # resolved once, not per iteration
    with _frozen(decoder):
        for it in range(max_it):
            check_stop(should_stop)
            p, s, b = _subset(p_all, s_all, b_all, k, config, gen)
            with decoder_autocast(bf16):
                pred = decoder(p, latent)
            loss = (_fit_loss(pred, s, b, config.clamp)
                    + latent_regulariser(latent, config.reg_weight))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            history.append(float(loss.detach()))
            if (it + 1) % w == 0:
                recent = float(np.mean(history[-w:]))
                if sched is not None:
                    sched.step(recent)
                if config.tol > 0 and it + 1 >= max(min_it, 2 * w):
                    before = float(np.mean(history[-2 * w : -w]))
                    if before <= 0 or (before - recent) / before < config.tol:
                        converged = True
                        break
        final = _final_losses(decoder, [latent], p_all, s_all, b_all, config, gen)[0]
    return FitResult(
        latent=latent.detach().clone(),
        loss=final,
        iterations=len(history),
        time_s=time.perf_counter() - t0,
        loss_history=history,
        converged=converged,
    )


def best_codes(decoder: torch.nn.Module, codes: torch.Tensor, points: np.ndarray,
               sdf: np.ndarray, k: int, config: FitConfig, subset: int = 1024,
               seed: int = 0) -> list[torch.Tensor]:
    """The ``k`` of ``codes`` (C, L) with the lowest clamped L1 on (a random ``subset`` of)
    the samples, best first: starting points for fits near shapes the decoder knows."""
    if k <= 0:
        return []
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(points), min(subset, len(points)), replace=False)
    p = torch.as_tensor(points[pick], dtype=torch.float32)
    s = torch.as_tensor(sdf[pick], dtype=torch.float32)
    losses = []
    with torch.no_grad(), decoder_autocast(config.bf16):
        for chunk in codes.split(32):  # batched passes, 32 codes each
            pred = decoder(p.expand(len(chunk), -1, -1), chunk)
            losses += [float(clamped_l1(row, s, config.clamp)) for row in pred]
    order = np.argsort(losses, kind="stable")[:k]
    return [codes[i].clone() for i in order]


@dataclass(frozen=True)
class Start:
    """One hypothesis of a batched fit: its initial code and whether it is a warm start (the
    warm recipe: ``lr_warm``, ``max_iterations_warm``) or a cold one."""

    latent: torch.Tensor  # (latent_size,)
    warm: bool


class _Plateau:
    """ReduceLROnPlateau's rule (mode min, relative threshold 1e-4, no cooldown) for one row."""

    def __init__(self, factor: float, patience: int) -> None:
        self.factor, self.patience = factor, patience
        self.best, self.bad = math.inf, 0

    def step(self, value: float, lr: float) -> float:
        if value < self.best * (1.0 - 1e-4):
            self.best, self.bad = value, 0
        else:
            self.bad += 1
        if self.bad > self.patience:
            self.bad = 0
            new = lr * self.factor
            return new if lr - new > 1e-8 else lr
        return lr


def fit_latents(
    decoder: torch.nn.Module,
    points: np.ndarray | torch.Tensor,
    sdf: np.ndarray | torch.Tensor,
    starts: list[Start],
    config: FitConfig | None = None,
    lower_bound: np.ndarray | torch.Tensor | None = None,
    should_stop: StopCheck = None,
) -> list[FitResult]:
    """:func:`fit_latent` for several starting codes at once, one batched decoder pass per
    iteration (the decoder multiplies each code once; the points are shared).

    Each start keeps its own recipe (cold or warm), learning rate schedule and early stop, and
    sees the same point subsets as a separate fit_latent with this config would, so the results
    equal separate fits up to float rounding; rows that have stopped leave the batch. The
    returned results are in the order of ``starts``; each ``time_s`` is the whole batch's.
    ``should_stop``: as in :func:`fit_latent`.
    """
    config = config or FitConfig()
    if not starts:
        return []
    t0 = time.perf_counter()
    p_all, s_all, b_all = _check_inputs(points, sdf, lower_bound)
    latent_size = decoder.config.latent_size
    rows = []
    for start in starts:
        z = start.latent.detach().float().reshape(-1).clone()
        if z.shape[0] != latent_size:
            raise ValueError(f"a start has {z.shape[0]} values, decoder expects {latent_size}")
        rows.append(z.requires_grad_(True))
    max_its = [config.max_iterations_warm if s.warm else config.max_iterations for s in starts]
    min_its = [_min_iterations(config, s.warm) for s in starts]
    lrs = [(config.lr_warm if config.lr_warm is not None else config.lr) if s.warm
           else config.lr for s in starts]
    opt = torch.optim.Adam([{"params": [z], "lr": lr} for z, lr in zip(rows, lrs, strict=True)])
    plateaus = [_Plateau(config.lr_factor, config.lr_patience) for _ in starts]

    gen = torch.Generator().manual_seed(config.seed)
    n = len(p_all)
    k = config.points_per_iteration if 0 < config.points_per_iteration < n else n
    histories: list[list[float]] = [[] for _ in starts]
    converged = [False] * len(starts)
    active = list(range(len(starts)))
    w = config.window
    bf16 = use_bf16(config.bf16)  # resolved once, not per iteration
    with _frozen(decoder):
        for it in range(max(max_its)):
            active = [i for i in active if it < max_its[i] and not converged[i]]
            if not active:
                break
            check_stop(should_stop)
            p, s, b = _subset(p_all, s_all, b_all, k, config, gen)
            codes = torch.stack([rows[i] for i in active])
            with decoder_autocast(bf16):
                pred = decoder(p.expand(len(active), -1, -1), codes)
            per_row = torch.stack([  # each row's objective, exactly as fit_latent's
                _fit_loss(pred[j], s, b, config.clamp)
                + latent_regulariser(rows[i], config.reg_weight) for j, i in enumerate(active)])
            opt.zero_grad(set_to_none=True)
            per_row.sum().backward()  # rows are independent: each gets its own gradient
            opt.step()
            for j, i in enumerate(active):
                hist = histories[i]
                hist.append(float(per_row[j].detach()))
                if len(hist) % w:
                    continue
                recent = float(np.mean(hist[-w:]))
                if config.scheduler == "plateau":
                    group = opt.param_groups[i]
                    group["lr"] = plateaus[i].step(recent, group["lr"])
                if config.tol > 0 and len(hist) >= max(min_its[i], 2 * w):
                    before = float(np.mean(hist[-2 * w : -w]))
                    if before <= 0 or (before - recent) / before < config.tol:
                        converged[i] = True
        finals = _final_losses(decoder, rows, p_all, s_all, b_all, config, gen)
    elapsed = time.perf_counter() - t0
    results = []
    for z, final, hist, conv in zip(rows, finals, histories, converged, strict=True):
        results.append(FitResult(latent=z.detach().clone(), loss=final, iterations=len(hist),
                                 time_s=elapsed, loss_history=hist, converged=conv))
    return results
