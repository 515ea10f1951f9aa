"""DeepSDF losses: clamped L1 on signed distances and the latent code regulariser.

The clamp concentrates the network's capacity near the surface: beyond +-delta (normalised
frame units, delta = 0.1 in TouchSDF) only the sign of the prediction matters.
"""

from __future__ import annotations

import torch


def clamped_l1(pred: torch.Tensor, target: torch.Tensor, delta: float) -> torch.Tensor:
    """mean |clamp(pred, -delta, delta) - clamp(target, -delta, delta)| (both clamped)."""
    if pred.shape != target.shape:
        raise ValueError(f"pred shape {tuple(pred.shape)} != target shape {tuple(target.shape)}")
    if not delta > 0:
        raise ValueError(f"clamp delta must be > 0, got {delta}")
    pred = pred.float().clamp(-delta, delta)
    target = target.float().clamp(-delta, delta)
    return (pred - target).abs().mean()


def bounded_clamped_l1(pred: torch.Tensor, target: torch.Tensor, lower_bound: torch.Tensor,
                       delta: float, dim: int | None = None) -> torch.Tensor:
    """clamped_l1 where ``lower_bound`` is False; where True the target is only a lower bound
    (free space: a prediction above it costs nothing, one below it the hinge). Broadcasts;
    ``dim``: the mean over that dimension (None: over all)."""
    r = pred.float().clamp(-delta, delta) - target.float().clamp(-delta, delta)
    err = torch.where(lower_bound, torch.relu(-r), r.abs())
    return err.mean() if dim is None else err.mean(dim=dim)


def latent_regulariser(latents: torch.Tensor, weight: float) -> torch.Tensor:
    """weight * mean over codes of ||z||^2 (the 1/sigma^2 ||z||^2 prior of DeepSDF, eq. 9).

    ``latents`` is (L,) for one code or (B, L) for one code per sample; averaging over B
    weights each shape by its share of the batch, as DeepSDF's per-sample loss does.
    """
    if latents.dim() == 1:
        latents = latents[None]
    if latents.dim() != 2:
        raise ValueError(f"latents must be 1-D or 2-D, got shape {tuple(latents.shape)}")
    return weight * latents.float().pow(2).sum(dim=1).mean()
