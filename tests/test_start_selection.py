"""start_selection: a cold start's fits compared on touches each was not refitted to."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from test_cold_restarts import SHORT_FIT, _patches
from touchsdf_recon.latent_fit import FitConfig
from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
from touchsdf_recon.start_selection import StartSelection, holdout_scores, touch_folds


def test_touches_are_dealt_round_robin_and_free_space_is_never_held_out() -> None:
    groups = np.array([7, 7, 3, 3, 3, -1, 9, 12, 20, -1, 5])
    fold = touch_folds(groups, 3)
    # touches in id order 3, 5, 7, 9, 12, 20 -> folds 0, 1, 2, 0, 1, 2
    want = {3: 0, 5: 1, 7: 2, 9: 0, 12: 1, 20: 2, -1: -1}
    assert fold.tolist() == [want[g] for g in groups], f"folds {fold.tolist()}"
    two = touch_folds(np.array([4, 4, 8, -1]), 5)
    assert two.tolist() == [0, 0, 1, -1], "fewer touches than folds: one fold per touch"


def test_too_few_touches_and_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="at least 2 touches"):
        touch_folds(np.array([3, 3, -1]), 5)
    with pytest.raises(ValueError, match="mode"):
        StartSelection(mode="vote")
    with pytest.raises(ValueError, match="folds >= 2"):
        StartSelection(folds=1)
    assert not StartSelection(mode="holdout").applies(3, 5), "below min_touches: by loss"
    assert not StartSelection(mode="holdout").applies(8, 1), "one candidate: nothing to choose"
    assert not StartSelection(mode="loss").applies(8, 5)
    assert StartSelection(mode="holdout").applies(4, 2)


class BinDecoder(torch.nn.Module):
    """A decoder whose code holds one SDF value per slab of x: refitting moves a slab's value
    only when samples of that slab are fitted, so a held-out touch keeps its start's value."""

    def __init__(self, bins: int) -> None:
        super().__init__()
        self.bins = bins
        self.config = type("Config", (), {"latent_size": bins})()

    def forward(self, points: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        index = ((points[..., 0] + 1) / 2 * self.bins).long().clamp(0, self.bins - 1)
        onehot = torch.nn.functional.one_hot(index, self.bins).float()
        return (onehot * (latent[..., None, :] if latent.dim() > 1 else latent)).sum(-1)


def test_held_out_touches_are_scored_and_never_fitted() -> None:
    """Four touches, one per slab of x, targets 0.02..0.08; a fifth slab holds lower-bound free
    space (touch -1). A zero code refitted on three touches gets those right and keeps 0 on the
    fourth: its score is the mean |target| of the held-out touches, 0.05. The exact code keeps
    its values: score ~0. Had the held-out touch been fitted too, the zero code would score ~0;
    had the free space been held out, its hinge (0.1 at the clamp) would be in the score."""
    bins, per_touch = 5, 10
    centres = -1 + (np.arange(bins) + 0.5) * 2 / bins
    targets = np.array([0.02, 0.04, 0.06, 0.08])
    groups = np.repeat([10, 11, 12, 13, -1], per_touch)
    points = np.zeros((len(groups), 3), np.float32)
    points[:, 0] = np.repeat(centres, per_touch)
    sdf = np.concatenate([np.repeat(targets, per_touch), np.full(per_touch, 0.5)])
    bound = groups == -1
    config = FitConfig(lr=0.002, lr_warm=0.002, scheduler="none", reg_weight=0.0, bf16=False,
                       tol=0.0)
    exact = torch.tensor([*targets, 0.5], dtype=torch.float32)
    scores = holdout_scores(BinDecoder(bins), [torch.zeros(bins), exact], points, sdf, bound,
                            groups, StartSelection(mode="holdout", folds=4, iterations=200),
                            config)
    assert scores[0] == pytest.approx(targets.mean(), abs=2e-3), (
        f"zero code scored {scores[0]:.4f}: held-out touches fitted, or free space scored?")
    assert scores[1] < 3e-3, f"the exact code scored {scores[1]:.4f}"


def _holdout_recon(mode: str = "holdout", **selection) -> Reconstructor:
    config = dataclasses.replace(
        ReconConfig.from_yaml(), fit_overrides={**SHORT_FIT, "bf16": False},
        start_selection=StartSelection(mode=mode, iterations=30, **selection))
    recon = Reconstructor(config)
    recon.set_object(np.eye(4), 1.0)  # the normalised frame is the world here
    return recon


def test_a_cold_start_keeps_the_fit_with_the_lowest_held_out_loss() -> None:
    by_holdout, by_loss = _holdout_recon(), _holdout_recon(mode="loss")
    for recon in (by_holdout, by_loss):
        for i, (points, normals) in enumerate(_patches("mug:1003", 4)):
            recon.add_patch(i, points, normals)
        recon.fit()
    choice = by_holdout.last_selection
    assert choice is not None, "4 touches at a cold start: the choice goes by hold-out"
    assert len(choice.losses) == 4, "the mean code and 3 training codes"
    assert choice.chosen == int(np.argmin(choice.holdout))
    kept = by_holdout.last_fit.result
    assert kept.loss == choice.losses[choice.chosen], "the kept fit is the chosen candidate"
    assert kept.time_s >= choice.time_s, "the fit's time includes the choice"
    assert by_loss.last_selection is None
    assert by_loss.last_fit.result.loss == pytest.approx(min(choice.losses), rel=1e-5), (
        "mode loss keeps the lowest of the same candidates' losses")


def test_few_touches_go_by_loss_and_a_staged_restart_is_chosen_among_all_fits() -> None:
    recon = _holdout_recon(min_touches=4)
    patches = list(_patches("bottle:1001", 8))
    for i, (points, normals) in enumerate(patches[:3]):
        recon.add_patch(i, points, normals)
    recon.fit()
    assert recon.last_selection is None, "3 touches < min_touches 4: by loss"
    for i, (points, normals) in enumerate(patches[3:], start=3):
        recon.add_patch(i, points, normals)
    first = recon.fit_first()  # 8 touches, last cold start at 3: a restart is due
    assert recon.restarts_pending()
    restart = recon.fit_pending()
    choice = recon.last_selection
    assert choice is not None and len(choice.losses) == 5, (
        "the warm fit, the mean code and 3 training codes compared together")
    assert choice.losses[0] == first.result.loss
    if choice.chosen == 0:
        assert restart is None and recon.last_fit is first, "the warm fit stands"
    else:
        assert restart is not None and restart.result.loss == choice.losses[choice.chosen]


def test_a_run_reports_each_hold_out_choice_and_shows_its_reconstructor() -> None:
    """reconstruct_object.run: the curve says which start the hold-out kept and which the loss
    would have, and on_checkpoint sees the Reconstructor with the candidates' codes."""
    from touchsdf_bringup.reconstruct_object import run

    config = _holdout_recon().config
    seen = []
    result = run("mug:1003", 4, 0, checkpoints=(4,), recon_config=config, progress=False,
                 final_resolution=64, on_checkpoint=lambda recon, entry: seen.append(
                     (recon.last_selection, entry)))
    assert len(seen) == 1, "one checkpoint, one call"
    choice, entry = seen[0]
    assert choice is not None and len(choice.latents) == len(choice.losses) == 4
    assert entry["truth"].category == "mug" and entry["touches"] == 4
    last = result.curve[-1]
    assert (last["start_chosen"], last["start_by_loss"]) == (choice.chosen, choice.by_loss)
    assert "truth" not in last, "the truth goes to the callback only"
