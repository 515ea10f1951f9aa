"""Which of a cold start's fits to keep: the lowest fit loss, or the best prediction of touches
the fit did not see.

At a cold start several fits (the warm chain, the mean code, the training codes) explain the
touches about equally well, and their losses rank their shapes poorly: on a real water bottle,
10 touches, touch losses 0.00061 and 0.00064 for F@1% 0.93 and 0.62 (docs/results.md, "Cold
starts that stop too early"). A fit that holds the right shape should also predict a touch it
was not fitted to. ``holdout`` selection splits the touches into folds; each candidate is
refitted briefly (the warm recipe, ``iterations``) from its own code on all folds but one and
scored on that one (the data term alone); the lowest mean held-out loss wins. The refit starts
from a code that saw the held-out fold, so the score is optimistic for every candidate alike;
a short refit is what lets a candidate that only fits by bending to each patch show it.
Measured on the real test split (session 25): worse than the loss on the means, at 5x the cost
of a cold start, and even the best candidate of each choice adds little (results.md, "Choosing
among the cold start's fits by held-out touches"); so ``mode: loss`` is shipped.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from .latent_fit import FitConfig, Start, StopCheck, data_losses, fit_latents

SELECTION_MODES = ("loss", "holdout")


@dataclass(frozen=True)
class StartSelection:
    """How the fits of a cold start are compared (config/recon.yaml ``start_selection``)."""

    mode: str = "loss"  # loss: the lowest fit loss; holdout: the lowest held-out touch loss
    folds: int = 5  # touches dealt round-robin (in touch order) into this many folds
    iterations: int = 100  # warm-recipe refit per candidate and fold (the early stop applies)
    min_touches: int = 4  # fewer touches: by fit loss (one touch has nothing to hold out)

    def __post_init__(self) -> None:
        if self.mode not in SELECTION_MODES:
            raise ValueError(f"start_selection mode must be one of {SELECTION_MODES}, "
                             f"got {self.mode!r}")
        if self.folds < 2 or self.iterations < 1 or self.min_touches < 2:
            raise ValueError("start_selection needs folds >= 2, iterations >= 1 and "
                             "min_touches >= 2")

    def applies(self, num_touches: int, num_candidates: int) -> bool:
        """Whether a choice among ``num_candidates`` fits of ``num_touches`` goes by hold-out."""
        return (self.mode == "holdout" and num_candidates > 1
                and num_touches >= self.min_touches)


def touch_folds(groups: np.ndarray, folds: int) -> np.ndarray:
    """Each sample's fold (-1: a sample of no touch, never held out): the touches, in the order
    of their ids, dealt round-robin into ``min(folds, touches)`` folds."""
    groups = np.asarray(groups)
    touches = np.unique(groups[groups >= 0])
    if len(touches) < 2:
        raise ValueError(f"hold-out needs at least 2 touches, got {len(touches)}")
    k = min(folds, len(touches))
    fold = np.full(len(groups), -1)
    for rank, touch in enumerate(touches):
        fold[groups == touch] = rank % k
    return fold


def holdout_scores(decoder: torch.nn.Module, latents: list[torch.Tensor], points: np.ndarray,
                   sdf: np.ndarray, bound: np.ndarray | None, groups: np.ndarray,
                   selection: StartSelection, config: FitConfig,
                   should_stop: StopCheck = None) -> np.ndarray:
    """Each candidate code's mean held-out loss over the folds (lower is better).

    ``groups`` (N,) is each sample's touch (-1 for samples of no touch, e.g. the table's free
    space, always fitted). Per fold, all candidates are refitted in one batched fit."""
    fold = touch_folds(groups, selection.folds)
    refit = replace(config, max_iterations_warm=selection.iterations)
    points = np.asarray(points, np.float32)
    sdf = np.asarray(sdf, np.float32)
    scores = np.zeros(len(latents))
    k = int(fold.max()) + 1
    for f in range(k):
        fit_rows, held = fold != f, fold == f
        fits = fit_latents(decoder, points[fit_rows], sdf[fit_rows],
                           [Start(z, warm=True) for z in latents], refit,
                           lower_bound=None if bound is None else bound[fit_rows],
                           should_stop=should_stop)
        scores += data_losses(decoder, [r.latent for r in fits], points[held], sdf[held],
                              None if bound is None else bound[held], config)
    return scores / k
