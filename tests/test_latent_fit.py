"""Test-time latent optimisation on a tiny auto-decoder trained on spheres of several radii."""

import dataclasses

import numpy as np
import pytest
import torch
from touchsdf_recon.decoder import Decoder, DecoderConfig, freeze_for_inference
from touchsdf_recon.latent_fit import (
    FitCancelledError,
    FitConfig,
    Start,
    fit_latent,
    fit_latents,
    initial_latent,
)
from touchsdf_recon.losses import clamped_l1
from touchsdf_recon.sdf_data import sample_balanced

RADII = (0.15, 0.25, 0.35)


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Tiny tensors: on a shared 2-core machine OpenMP barriers cost more than the math."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def sphere_family():
    """Auto-decoder (decoder + one latent per radius) trained jointly for ~2 s."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    cfg = DecoderConfig(latent_size=8, hidden_width=48, num_layers=3, skip_layers=(),
                        num_frequencies=2, weight_norm=False)
    dec = Decoder(cfg)
    latents = torch.nn.Parameter(torch.randn(len(RADII), 8) * 0.01)
    pool = np.concatenate([rng.uniform(-1, 1, (10000, 3)), rng.uniform(-0.5, 0.5, (30000, 3))])
    norms = np.linalg.norm(pool, axis=1)
    sdfs = [(norms - r).astype(np.float32) for r in RADII]
    x_all = torch.from_numpy(pool.astype(np.float32))
    opt = torch.optim.Adam(
        [{"params": dec.parameters(), "lr": 5e-3}, {"params": [latents], "lr": 1e-2}]
    )
    for _ in range(400):
        xs, ts, ids = [], [], []
        for i, s in enumerate(sdfs):
            idx = sample_balanced(s, 512, rng)
            xs.append(x_all[idx])
            ts.append(torch.from_numpy(s[idx]))
            ids.append(torch.full((512,), i))
        ids_t = torch.cat(ids)
        loss = clamped_l1(dec(torch.cat(xs), latents[ids_t]), torch.cat(ts), 0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return freeze_for_inference(dec), latents.detach()


def _touch_points(radius, n, seed, offsets=(0.0, 0.01, -0.01)):
    """Surface points of a sphere plus samples along the normal, as the recon node makes them."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = np.concatenate([d * (radius + o) for o in offsets])
    sdf = np.concatenate([np.full(n, o) for o in offsets])
    return pts.astype(np.float32), sdf.astype(np.float32)


def _decoded_radius(dec, z):
    """Radius where the decoded SDF crosses zero along a few rays (bisection-free scan)."""
    r = np.linspace(0.05, 0.6, 551, dtype=np.float32)
    radii = []
    for d in np.eye(3, dtype=np.float32):
        with torch.no_grad():
            v = dec(torch.from_numpy(r[:, None] * d), z).numpy()
        radii.append(r[np.argmax(v > 0)])
    return float(np.mean(radii))


def test_training_family_is_usable(sphere_family):
    dec, latents = sphere_family
    for i, radius in enumerate(RADII):
        assert _decoded_radius(dec, latents[i]) == pytest.approx(radius, abs=0.02)


def test_fit_lowers_the_loss_and_recovers_an_unseen_radius(sphere_family):
    dec, latents = sphere_family
    pts, sdf = _touch_points(0.3, 300, seed=1)
    cfg = FitConfig(lr=1e-2, max_iterations=400, bf16=False, tol=1e-3, window=20)
    start = initial_latent(cfg, 8, latents.mean(0))
    with torch.no_grad():
        pred = dec(torch.from_numpy(pts), start)
        start_loss = float(clamped_l1(pred, torch.from_numpy(sdf), 0.1))
    res = fit_latent(dec, pts, sdf, cfg, mean_latent=latents.mean(0))
    assert res.loss < 0.3 * start_loss, f"loss {start_loss:.4f} -> {res.loss:.4f}"
    assert res.loss_history[-1] < res.loss_history[0]
    assert res.converged and res.iterations < 400, "tolerance test should stop it early"
    assert len(res.loss_history) == res.iterations and res.time_s > 0
    assert _decoded_radius(dec, res.latent) == pytest.approx(0.3, abs=0.02)
    assert not any(p.requires_grad for p in dec.parameters()), "decoder must stay frozen"


def test_warm_start_converges_faster_than_cold(sphere_family):
    dec, latents = sphere_family
    cfg = FitConfig(lr=1e-2, max_iterations=400, max_iterations_warm=400, lr_warm=5e-3,
                    bf16=False, tol=1e-3, window=10, points_per_iteration=256)
    pts, sdf = _touch_points(0.3, 200, seed=2)
    cold = fit_latent(dec, pts, sdf, cfg, mean_latent=latents.mean(0))
    more_pts, more_sdf = _touch_points(0.3, 220, seed=3)
    warm = fit_latent(dec, more_pts, more_sdf, cfg, init_latent=cold.latent)
    assert warm.iterations < cold.iterations, (warm.iterations, cold.iterations)
    assert warm.loss <= cold.loss * 1.5


def test_random_init_bf16_and_subsampling_still_fit(sphere_family):
    dec, _ = sphere_family
    pts, sdf = _touch_points(0.2, 400, seed=4)
    cfg = FitConfig(lr=1e-2, max_iterations=300, init="random", bf16=True,
                    points_per_iteration=300, tol=1e-3)
    res = fit_latent(dec, pts, sdf, cfg)
    assert _decoded_radius(dec, res.latent) == pytest.approx(0.2, abs=0.03)
    assert res.latent.dtype == torch.float32 and res.latent.shape == (8,)


def test_bad_inputs_raise(sphere_family):
    dec, latents = sphere_family
    pts, sdf = _touch_points(0.3, 10, seed=5)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        fit_latent(dec, pts[:, :2], sdf, FitConfig(init="random"))
    with pytest.raises(ValueError, match="sdf must have shape"):
        fit_latent(dec, pts, sdf[:-1], FitConfig(init="random"))
    with pytest.raises(ValueError, match="mean training latent"):
        fit_latent(dec, pts, sdf, FitConfig(init="mean"))
    with pytest.raises(ValueError, match="init_latent has 3"):
        fit_latent(dec, pts, sdf, FitConfig(), init_latent=torch.zeros(3))
    with pytest.raises(ValueError, match="init"):
        FitConfig(init="zeros")
    with pytest.raises(ValueError, match="lr_warm"):
        FitConfig(lr_warm=0.0)


def test_long_sessions_fit_on_bounded_subsets_and_still_recover_the_shape(sphere_family):
    """Above full_pass_points the subsets are drawn with replacement and the final loss is
    estimated on a subset: the fit must still find the radius, and its loss must agree with
    the all-points loss of the same latent."""
    dec, _ = sphere_family
    pts, sdf = _touch_points(0.25, 400, seed=6)
    cfg = FitConfig(lr=1e-2, max_iterations=300, init="random", bf16=False,
                    points_per_iteration=128, tol=1e-3, full_pass_points=len(pts) // 4)
    res = fit_latent(dec, pts, sdf, cfg)
    assert _decoded_radius(dec, res.latent) == pytest.approx(0.25, abs=0.03)
    frozen = FitConfig(max_iterations_warm=1, lr=1e-12, bf16=False)  # all points, latent kept
    exact = fit_latent(dec, pts, sdf, frozen, init_latent=res.latent)
    assert res.loss == pytest.approx(exact.loss, rel=0.3, abs=1e-4), (res.loss, exact.loss)
    with pytest.raises(ValueError, match="full_pass_points"):
        FitConfig(full_pass_points=0)


def test_a_batched_fit_equals_separate_fits_of_each_start(sphere_family):
    """fit_latents runs several starts in one batched pass; each must end where fit_latent
    from the same start ends (same recipe, schedule, subsets and early stop), float32."""
    from touchsdf_recon.latent_fit import Start, fit_latents

    dec, latents = sphere_family
    pts, sdf = _touch_points(0.3, 200, seed=3)
    config = FitConfig(lr=1e-2, lr_warm=3e-3, max_iterations=120, max_iterations_warm=60,
                       points_per_iteration=256, tol=0.01, min_iterations=40, bf16=False,
                       scheduler="plateau", lr_patience=1)
    mean = latents.mean(0)
    starts = [Start(latents[0], warm=True), Start(initial_latent(config, 8, mean), warm=False),
              Start(latents[2], warm=True)]
    batched = fit_latents(dec, pts, sdf, starts, config)
    for start, got in zip(starts, batched, strict=True):
        alone = fit_latent(dec, pts, sdf, config, mean_latent=mean,
                           init_latent=start.latent if start.warm else None)
        assert got.iterations == alone.iterations, (
            f"{'warm' if start.warm else 'cold'} start: {got.iterations} iterations batched, "
            f"{alone.iterations} alone")
        assert got.loss == pytest.approx(alone.loss, rel=1e-4)
        torch.testing.assert_close(got.latent, alone.latent, atol=1e-4, rtol=1e-3)
    assert len({r.iterations for r in batched}) > 1, "the starts should stop at different times"
    assert fit_latents(dec, pts, sdf, [], config) == []


def test_cold_starts_run_their_minimum_and_warm_starts_keep_their_early_stop(sphere_family):
    """min_iterations_cold holds a cold start (mean code) past a tolerance test that would stop
    it at its second window, in fit_latent and fit_latents alike; warm starts stop as before."""
    dec, latents = sphere_family
    pts, sdf = _touch_points(0.3, 200, seed=6)
    mean = latents.mean(0)
    loose = FitConfig(lr=1e-2, lr_warm=3e-3, max_iterations=300, max_iterations_warm=300,
                      tol=0.99, window=10, bf16=False)  # a window not 99 % below the last stops
    held = dataclasses.replace(loose, min_iterations_cold=150)
    assert fit_latent(dec, pts, sdf, loose, mean_latent=mean).iterations == 20, \
        "the loose tolerance should stop a plain cold fit at its second window"
    cold = fit_latent(dec, pts, sdf, held, mean_latent=mean)
    assert cold.iterations >= 150, f"cold fit stopped at {cold.iterations} < min_iterations_cold"
    warm = fit_latent(dec, pts, sdf, held, init_latent=latents[1])
    assert warm.iterations == 20, f"a warm fit should ignore min_iterations_cold ({warm.iterations})"
    batched = fit_latents(dec, pts, sdf, [Start(latents[1], warm=True),
                                          Start(initial_latent(held, 8, mean), warm=False)], held)
    assert [r.iterations for r in batched] == [warm.iterations, cold.iterations], \
        "the batched fit should hold its cold row as long as fit_latent does, and no longer"
    with pytest.raises(ValueError, match="min_iterations"):
        FitConfig(min_iterations_cold=-1)


def test_a_fit_asked_to_stop_ends_at_the_next_iteration(sphere_family):
    dec, latents = sphere_family
    pts, sdf = _touch_points(0.35, 200, 0)
    asked = []

    def stop_after_3() -> bool:
        asked.append(1)
        return len(asked) > 3

    config = FitConfig(lr=1e-2, max_iterations=500)
    with pytest.raises(FitCancelledError):
        fit_latent(dec, pts, sdf, config, mean_latent=latents.mean(0), should_stop=stop_after_3)
    assert len(asked) == 4, f"asked {len(asked)} times: once per iteration, then it stopped"
    asked.clear()
    with pytest.raises(FitCancelledError):
        fit_latents(dec, pts, sdf, [Start(latents[0], warm=True), Start(latents[1], warm=False)],
                    config, should_stop=stop_after_3)
    assert len(asked) == 4
    result = fit_latent(dec, pts, sdf, FitConfig(lr=1e-2, max_iterations=5),
                        mean_latent=latents.mean(0), should_stop=lambda: False)
    assert result.iterations == 5, "a stop test that says no changes nothing"
