"""Active touch: the shape uncertainty of a fitted code and the ranking of candidate touches.

A toy decoder with a known answer: a sphere whose radius each latent value bends along one of
six directions. Where the fit has seen the surface the posterior is certain; the best touch is
on a bump nothing has observed. Then the same core on the shipped model and a real sim session:
suggestions respect the table and the touched patches, and a guided touch finds a surface that
lies centimetres off the suggested point.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from touchsdf_recon.active_touch import (
    ActiveTouchConfig,
    code_posterior,
    committee_information,
    free_space_proposals,
    patch_discs,
    posterior_covariance,
    prior_precision,
    rank_touches,
    sdf_jacobians,
    spread_out,
    surface_proposals,
    surface_variance_removed,
)
from touchsdf_recon.touch_suggestions import POOL_STAGES

DIRECTIONS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                      dtype=np.float32)


class BumpySphere(torch.nn.Module):
    """SDF |x| - 0.5 - sum_k z_k exp(-|x/|x| - d_k|^2 / 0.3): code value k moves the surface
    near direction d_k and nowhere else (approximately)."""

    class config:  # noqa: N801 - mimics DecoderConfig's attribute
        latent_size = len(DIRECTIONS)

    def forward(self, xyz: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        r = xyz.norm(dim=1).clamp_min(1e-6)
        unit = xyz / r[:, None]
        bumps = torch.exp(-((unit[:, None, :] - torch.as_tensor(DIRECTIONS)) ** 2).sum(-1) / 0.3)
        z = latent if latent.dim() == 2 else latent[None].expand(len(xyz), -1)
        return r - 0.5 - (bumps * z).sum(dim=1)


def _on_sphere(direction: np.ndarray, n: int, spread: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = direction + spread * rng.normal(size=(n, 3))
    return 0.5 * d / np.linalg.norm(d, axis=1, keepdims=True)


def test_jacobians_match_finite_differences() -> None:
    decoder, z = BumpySphere(), torch.zeros(6)
    pts = _on_sphere(DIRECTIONS[0], 5, 0.3, 0)
    sdf, jz, jx = sdf_jacobians(decoder, z, pts)
    eps = 1e-3
    for k in range(6):
        dz = torch.zeros(6)
        dz[k] = eps
        fd = (decoder(torch.as_tensor(pts, dtype=torch.float32), z + dz)
              - decoder(torch.as_tensor(pts, dtype=torch.float32), z - dz)) / (2 * eps)
        np.testing.assert_allclose(jz[:, k], fd.numpy(), atol=2e-3,
                                   err_msg=f"d sdf / d z_{k} differs from finite differences")
    np.testing.assert_allclose(jx, pts / 0.5, atol=1e-4, err_msg="sphere SDF gradient is radial")
    np.testing.assert_allclose(sdf, 0.0, atol=1e-5)


def test_prior_precision_inverts_the_code_covariance() -> None:
    codes = torch.as_tensor(np.random.default_rng(0).normal(size=(400, 6)) * [1, 2, 3, 1, 1, 1])
    prec = prior_precision(codes, shrinkage=0.0)
    cov = torch.cov(codes.double().T)
    np.testing.assert_allclose((prec @ cov).numpy(), np.eye(6), atol=1e-8)
    # shrinkage keeps a rank-deficient set invertible
    assert torch.isfinite(prior_precision(codes[:3], shrinkage=0.1)).all()


def test_observing_a_region_makes_it_certain_and_leaves_the_rest_uncertain() -> None:
    decoder, z = BumpySphere(), torch.zeros(6)
    prec = torch.eye(6, dtype=torch.float64) / 0.05**2  # prior std 0.05 per code value
    seen = np.concatenate([_on_sphere(DIRECTIONS[k], 40, 0.15, k) for k in (0, 2, 4)])
    _, J, _ = sdf_jacobians(decoder, z, seen)
    sigma = posterior_covariance(prec, J, noise_std=0.005).numpy()
    std = np.sqrt(np.diag(sigma))
    assert std[[0, 2, 4]].max() < 0.2 * std[[1, 3, 5]].min(), (
        f"code values of observed bumps should be far more certain than the rest: {std}")


def test_the_best_touch_is_on_an_unobserved_bump() -> None:
    decoder, z = BumpySphere(), torch.zeros(6)
    prec = torch.eye(6, dtype=torch.float64) / 0.05**2
    config = ActiveTouchConfig(proposal_points=4000, candidates=400, patch_radius_m=0.01,
                               noise_std_m=0.001, max_patch_deviation_m=0.02)
    seen = np.concatenate([_on_sphere(DIRECTIONS[k], 40, 0.15, k) for k in (0, 1, 2, 3, 4)])
    points, normals = surface_proposals(decoder, z, config, np.random.default_rng(0))
    assert len(points) > 100, "proposals should reach the sphere"
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 0.5, atol=config.on_surface)
    np.testing.assert_allclose(normals, points / 0.5, atol=0.02)
    ranked = rank_touches(decoder, z, prec, seen, points, normals, config, scale_m=0.2)
    assert np.all(np.diff(ranked.scores) <= 1e-12), "candidates come best first"
    best = ranked.points[:10] / 0.5
    assert (best @ DIRECTIONS[5] > 0.8).all(), (
        f"the 10 best touches should face -z, the one bump nothing observed: {best}")
    worst = ranked.points[-10:] / 0.5
    assert (worst @ DIRECTIONS[5] < 0.5).all()
    assert ranked.surface_std[:10].min() > 5 * np.median(ranked.surface_std[-50:])


def test_edges_are_not_suggested() -> None:
    """A candidate whose tangent disc leaves the surface (a rim) gives a grazing contact."""
    decoder, z = BumpySphere(), torch.zeros(6)
    prec = torch.eye(6, dtype=torch.float64)
    points, normals = _on_sphere(DIRECTIONS[0], 20, 0.3, 1), None
    normals = points / 0.5
    config = ActiveTouchConfig(patch_radius_m=0.04, max_patch_deviation_m=0.001)
    # at scale 0.2 the disc radius is 0.2 normalised: the sphere (radius 0.5) falls 0.02 away
    ranked = rank_touches(decoder, z, prec, points[:2], points, normals, config, scale_m=0.2)
    assert len(ranked.points) == 0, "a strongly curved surface is no patch at this radius"
    ranked = rank_touches(decoder, z, prec, points[:2], points, normals,
                          dataclasses.replace(config, max_patch_deviation_m=0.01), scale_m=0.2)
    assert len(ranked.points) == len(points)


def test_free_space_candidates_lie_where_an_unobserved_part_may_be() -> None:
    """Free space in front of the one bump nothing observed may hold surface (its SDF is
    uncertain there); in front of observed bumps it may not. The best free-space touches face
    that bump, and they rank with surface candidates by the same information."""
    decoder, z = BumpySphere(), torch.zeros(6)
    prec = torch.eye(6, dtype=torch.float64) / 0.05**2
    config = ActiveTouchConfig(proposal_points=20000, patch_radius_m=0.01, noise_std_m=0.001,
                               max_patch_deviation_m=0.02, free_space_z=2.0)
    seen = np.concatenate([_on_sphere(DIRECTIONS[k], 40, 0.15, k) for k in (0, 1, 2, 3, 4)])
    sigma = code_posterior(decoder, z, prec, seen, config, scale_m=0.2)
    points, normals, levels = free_space_proposals(decoder, z, sigma, config,
                                                   np.random.default_rng(0))
    assert len(points) > 20, "free space in front of the unobserved bump should qualify"
    radius = np.linalg.norm(points, axis=1)
    np.testing.assert_allclose(levels, radius - 0.5, atol=1e-5)
    assert (levels > config.on_surface).all() and (levels < config.near_surface).all()
    np.testing.assert_allclose(normals, points / radius[:, None], atol=1e-3)
    facing = points / radius[:, None] @ DIRECTIONS[5]
    assert np.mean(facing > 0.7) > 0.8, (
        f"free-space candidates should face -z, the unobserved bump: {np.mean(facing > 0.7):.2f}")
    far = levels > 0.03  # well in front of the surface: only where the bump may grow
    assert far.any() and (facing[far] > 0.7).all()
    ranked = rank_touches(decoder, z, prec, seen, points, normals, config, 0.2, levels=levels,
                          sigma=sigma)
    assert len(ranked.points) == len(points), "a sphere's level sets are flat enough here"
    np.testing.assert_allclose(ranked.levels, np.linalg.norm(ranked.points, axis=1) - 0.5,
                               atol=1e-5)


def test_patch_discs_lie_in_the_tangent_plane() -> None:
    points = np.array([[0.0, 0.0, 0.5], [0.3, 0.4, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]])
    discs = patch_discs(points, normals, 0.1, 8)
    assert discs.shape == (2, 8, 3)
    offsets = discs - points[:, None]
    np.testing.assert_allclose(np.einsum("cmk,ck->cm", offsets, normals), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(offsets[:, 1:], axis=2), 0.07, atol=1e-12)


def test_spread_out_keeps_suggestions_apart() -> None:
    points = np.array([[0, 0, 0], [0.001, 0, 0], [0.05, 0, 0], [0.051, 0, 0], [0.2, 0, 0.0]])
    np.testing.assert_array_equal(spread_out(points, 5, 0.01), [0, 2, 4])
    np.testing.assert_array_equal(spread_out(points, 2, 0.01), [0, 2])


def test_the_committee_points_where_its_members_disagree_with_the_fit() -> None:
    """A member whose surface bulges 0.05 out at +x (and agrees elsewhere): the candidate at +x
    carries (0.05 / noise)^2 / 2 nats, the one at +y almost nothing; a member 1.0 off is
    counted at the clamp; no member, no bonus."""
    decoder, noise, clamp = BumpySphere(), 0.01, 0.1
    member = torch.zeros(len(DIRECTIONS))
    member[0] = 0.05  # bulge towards +x
    points = 0.5 * DIRECTIONS[[0, 2, 4]]  # +x, +y, +z on the current fit's sphere (code 0)
    info = committee_information(decoder, [member], points, np.zeros(3), noise, clamp)
    assert info[0] == pytest.approx(0.5 * (0.05 / noise) ** 2, rel=0.05), f"+x: {info[0]:.2f}"
    assert info[1] < 0.05 * info[0] and info[2] < 0.05 * info[0], f"elsewhere: {info[1:]}"
    far = torch.zeros(len(DIRECTIONS))
    far[0] = 1.0
    both = committee_information(decoder, [member, far], points[:1], np.zeros(1), noise, clamp)
    assert both[0] == pytest.approx((info[0] + 0.5 * (clamp / noise) ** 2) / 2, rel=0.05), (
        "the mean over members, the far one at the clamp")
    assert not committee_information(decoder, [], points, np.zeros(3), noise, clamp).any()


def test_the_surface_variance_a_patch_removes_is_the_posteriors_fall() -> None:
    """surface_variance_removed against the posterior recomputed with the patch's rows added:
    the mean over the surface samples of g Sigma g^T before less after."""
    rng = np.random.default_rng(4)
    L, m, S, noise = 6, 5, 40, 0.02
    root = rng.normal(size=(L, L))
    sigma = torch.as_tensor(root @ root.T / L + 0.1 * np.eye(L))
    G = torch.as_tensor(rng.normal(size=(3, m, L)))
    surface_G = torch.as_tensor(rng.normal(size=(S, L)))
    removed = surface_variance_removed(G, sigma, surface_G, noise)
    for c in range(3):
        after = torch.linalg.inv(torch.linalg.inv(sigma) + G[c].T @ G[c] / noise**2)
        fall = (((surface_G @ sigma) * surface_G).sum(1)
                - ((surface_G @ after) * surface_G).sum(1)).mean()
        assert float(removed[c]) == pytest.approx(float(fall), rel=1e-6), (
            f"candidate {c}: {float(removed[c]):.6g} against the recomputed {float(fall):.6g}")


class RadiusAndBump(torch.nn.Module):
    """SDF |x| - 0.5 - z_0 - z_1 exp(-|x/|x| - (1,0,0)|^2 / 0.1): code value 0 moves the whole
    surface, value 1 a small bump at +x (about 1/40 of the surface)."""

    class config:  # noqa: N801 - mimics DecoderConfig's attribute
        latent_size = 2

    def forward(self, xyz: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        r = xyz.norm(dim=1).clamp_min(1e-6)
        bump = torch.exp(-((xyz / r[:, None] - torch.tensor([1.0, 0.0, 0.0])) ** 2).sum(1) / 0.1)
        z = latent if latent.dim() == 2 else latent[None].expand(len(xyz), -1)
        return r - 0.5 - z[:, 0] - z[:, 1] * bump


def test_surface_variance_prefers_a_touch_that_pins_the_whole_surface() -> None:
    """The radius (prior std 0.02) moves all the surface, the bump (std 0.05) a small cap at +x.
    The information about the code is largest on the bump (both values seen at once, the more
    uncertain sum, which the small patch barely tells apart); the surface variance falls most
    where a touch pins the radius alone, since it moves the whole surface (on the cap it removes
    about half as much)."""
    decoder, z = RadiusAndBump(), torch.zeros(2)
    prec = torch.diag(torch.tensor([1 / 0.02**2, 1 / 0.05**2], dtype=torch.float64))
    config = ActiveTouchConfig(proposal_points=4000, patch_radius_m=0.002, noise_std_m=0.001,
                               max_patch_deviation_m=0.02)
    points, normals = surface_proposals(decoder, z, config, np.random.default_rng(0))
    on_bump = points[:, 0] / 0.5 > 0.97
    assert on_bump.any() and (~on_bump).sum() > 100
    informed = rank_touches(decoder, z, prec, np.zeros((0, 3)), points, normals, config, 0.2)
    assert informed.points[0, 0] / 0.5 > 0.97, (
        f"the information should peak on the bump: best at {informed.points[0]}")
    pinning = rank_touches(decoder, z, prec, np.zeros((0, 3)), points, normals,
                           dataclasses.replace(config, objective="surface_variance"), 0.2,
                           surface_points=points)
    assert pinning.points[0, 0] / 0.5 < 0.9, (
        f"the surface variance should fall most off the bump: best at {pinning.points[0]}")
    bump_best = pinning.scores[pinning.points[:, 0] / 0.5 > 0.97].max()
    assert bump_best < 0.6 * pinning.scores[0], (
        f"a touch on the bump removes {bump_best:.3g} mm^2, one off it {pinning.scores[0]:.3g}")
    # a touch off the bump pins the radius: the mean variance of 0.02^2 (normalised), 16 mm^2 at
    # 0.2 m, falls by nearly all of it
    assert pinning.scores[0] == pytest.approx((0.02 * 200) ** 2, rel=0.1), pinning.scores[0]
    with pytest.raises(ValueError, match="surface_points"):
        rank_touches(decoder, z, prec, np.zeros((0, 3)), points, normals,
                     dataclasses.replace(config, objective="surface_variance"), 0.2)


def test_the_uniform_control_orders_the_same_candidates_at_random() -> None:
    """objective "uniform" keeps exactly the candidates the information ranking keeps (the same
    edge filter) in an order drawn from the rng: two rngs of one seed agree, another seed
    differs, and the best of the information ranking is not systematically first."""
    decoder, z = RadiusAndBump(), torch.zeros(2)
    prec = torch.diag(torch.tensor([1 / 0.02**2, 1 / 0.05**2], dtype=torch.float64))
    config = ActiveTouchConfig(proposal_points=4000, patch_radius_m=0.002, noise_std_m=0.001)
    points, normals = surface_proposals(decoder, z, config, np.random.default_rng(0))
    informed = rank_touches(decoder, z, prec, np.zeros((0, 3)), points, normals, config, 0.2)
    uniform = dataclasses.replace(config, objective="uniform")

    def ranked(seed: int):
        return rank_touches(decoder, z, prec, np.zeros((0, 3)), points, normals, uniform, 0.2,
                            rng=np.random.default_rng(seed))

    first, again, other = ranked(1), ranked(1), ranked(2)
    assert len(first.points) == len(informed.points) > 100, (
        f"uniform kept {len(first.points)} candidates, the information ranking "
        f"{len(informed.points)}")
    def rows(p: np.ndarray) -> np.ndarray:
        return p[np.lexsort(p.T)]

    assert np.array_equal(rows(first.points), rows(informed.points)), (
        "uniform should rank the same candidates as the information ranking")
    assert np.array_equal(first.points, again.points), "one seed should give one order"
    assert not np.array_equal(first.points, other.points), "another seed should reorder"
    assert np.all(np.diff(first.scores) <= 0) and 0 <= first.scores.min() <= first.scores.max() < 1
    bump_share = np.mean(first.points[:20, 0] / 0.5 > 0.97)
    assert bump_share < 0.5, f"{bump_share:.0%} of uniform's first 20 lie on the bump"
    with pytest.raises(ValueError, match="rng"):
        rank_touches(decoder, z, prec, np.zeros((0, 3)), points, normals, uniform, 0.2)


def test_a_smaller_proposal_box_puts_more_proposals_on_the_surface() -> None:
    """The same number of box points drawn from [-0.6, 0.6]^3 instead of [-1, 1]^3 (a shape of
    diagonal 1 lies within +-0.5) lands several times more of them on the predicted surface,
    and all of them still on it."""
    decoder, z = RadiusAndBump(), torch.zeros(2)
    config = ActiveTouchConfig(proposal_points=4000, proposal_half_width=1.0)
    wide, _ = surface_proposals(decoder, z, config, np.random.default_rng(0))
    tight, normals = surface_proposals(
        decoder, z, dataclasses.replace(config, proposal_half_width=0.6),
        np.random.default_rng(0))
    assert len(tight) > 2.5 * len(wide), (
        f"{len(tight)} proposals from the tight box, {len(wide)} from the decoder's")
    radius = np.linalg.norm(tight, axis=1)
    assert np.abs(radius - 0.5).max() < 0.05, "proposals should lie on the sphere"
    assert np.allclose((normals * tight).sum(1) / radius, 1.0, atol=0.05)


def test_config_refuses_nonsense() -> None:
    for bad in ({"candidates": 0}, {"patch_points": 1}, {"noise_std_m": 0.0},
                {"prior_shrinkage": 2.0}, {"min_normal_z": -3.0},
                {"free_space_candidates": -1}, {"free_space_z": 0.0},
                {"committee_weight": -1.0}, {"committee_loss_ratio": 0.5},
                {"committee_points": 0}, {"objective": "entropy"}, {"variance_points": 0},
                {"proposal_half_width": 0.0}, {"proposal_half_width": 1.5},
                {"objective": "surface_variance", "committee_weight": 1.0},
                {"table_clearance_m": float("nan")}):
        with pytest.raises(ValueError):
            ActiveTouchConfig(**bad)


# ------------------------------------------------------------------ the shipped model, real sim
@pytest.fixture(scope="module")
def mug_session():
    from touchsdf_sim.session import SimSession

    session = SimSession("mug:1003", seed=3)
    yield session
    session.close()


def _random_touches(session, count: int) -> list:
    touches = []
    while len(touches) < count:
        result = session.touch()
        if result.ok:
            touches.append(result)
    return touches


def _outward_touch(session):
    """A random touch on the outside of the object, facing away from its centre, with a patch
    well above the grazing limit: a target any approach along its normal reaches."""
    centre = session.placement.pose[:3, 3]
    return next(t for t in _random_touches(session, 40)
                if np.dot(t.target_normal, t.target_point - centre)
                > 0.5 * np.linalg.norm(t.target_point - centre) and t.num_patch_hits > 300)


def test_a_guided_touch_finds_a_surface_off_the_suggested_point(mug_session) -> None:
    """A suggestion is a point on the *predicted* surface; the true one may be a centimetre away.
    The search distance lets the press start farther out and go deeper."""
    good = _outward_touch(mug_session)
    point, normal = good.target_point, good.target_normal
    outside = point + 0.008 * normal  # the estimate lies 8 mm in front of the true surface
    plain = mug_session.sampler.touch(None, outside, normal, roll_rad=0.0)
    assert not plain.ok and "no contact" in plain.skip_reason, plain.skip_reason
    guided = mug_session.sampler.touch(None, outside, normal, roll_rad=0.0, search_m=0.012)
    assert guided.ok, guided.skip_reason
    assert np.linalg.norm(guided.patch_points_world.mean(0) - point) < 0.01
    inside = point - 0.005 * normal  # the estimate lies 5 mm inside the object
    assert not mug_session.sampler.touch(None, inside, normal, roll_rad=0.0).ok
    assert mug_session.sampler.touch(None, inside, normal, roll_rad=0.0, search_m=0.01).ok
    with pytest.raises(ValueError, match="search_m"):
        mug_session.sampler.touch(None, point, normal, search_m=float("nan"))


def test_touch_suggested_tries_the_next_target_and_counts_why(mug_session) -> None:
    """The roll is fixed, so that the good target is pressed with the roll that reached it
    (a roll drawn from the session's generator could take it out of IK reach)."""
    from touchsdf_sim.touch import BELOW_TABLE

    sampling = mug_session.sampler.config
    try:
        mug_session.sampler.config = dataclasses.replace(sampling, roll="fixed", roll_rad=0.0)
        good = _outward_touch(mug_session)
        below = np.array([0.4, 0.0, -0.05])  # under the table: the sensor cannot go there
        before = mug_session.next_touch_id
        result, reasons = mug_session.touch_suggested(
            np.stack([below, good.target_point]),
            np.stack([[0.0, 0.0, 1.0], good.target_normal]), np.array([0.001, 0.001]))
    finally:
        mug_session.sampler.config = sampling
    assert result is not None and result.ok, reasons
    assert reasons == {BELOW_TABLE: 1}, reasons
    assert mug_session.next_touch_id == before + 1
    none, reasons = mug_session.touch_suggested(below[None], np.array([[0.0, 0.0, 1.0]]),
                                                np.array([0.001]))
    assert none is None and sum(reasons.values()) == 1


def test_targets_the_arm_model_refuses_cost_no_press(mug_session) -> None:
    """guided_max_tries counts presses: a target below the table (refused by the arm model,
    no motion) is passed over, a press that finds nothing is a try, and the candidates end at
    guided_max_candidates. The roll is fixed, so that the good target stays reachable."""
    from touchsdf_sim.touch import ARM_MODEL_SKIPS, BELOW_TABLE

    below = np.array([0.4, 0.0, -0.05])
    up = np.array([0.0, 0.0, 1.0])
    shipped, sampling = mug_session.touch_config, mug_session.sampler.config
    try:
        mug_session.sampler.config = dataclasses.replace(sampling, roll="fixed", roll_rad=0.0)
        centre = mug_session.placement.pose[:3, 3]
        good = next(t for t in _random_touches(mug_session, 40)
                    if np.dot(t.target_normal, t.target_point - centre)
                    > 0.5 * np.linalg.norm(t.target_point - centre) and t.num_patch_hits > 300
                    and mug_session.sampler.touch(None, t.target_point, t.target_normal,
                                                  search_m=0.01).ok)
        above = np.array([*good.target_point[:2], 0.35])  # free space high above the mug
        mug_session.touch_config = dataclasses.replace(shipped, guided_max_tries=1,
                                                       guided_max_candidates=4)
        result, reasons = mug_session.touch_suggested(
            np.stack([below, below, good.target_point]), np.stack([up, up, good.target_normal]),
            np.full(3, 0.001))
        assert result is not None and result.ok, (
            f"two refusals by the arm model should not use up the one press: {reasons}")
        assert reasons == {BELOW_TABLE: 2}, reasons
        result, reasons = mug_session.touch_suggested(
            np.stack([above, good.target_point]), np.stack([up, good.target_normal]),
            np.full(2, 0.001))
        assert result is None and sum(reasons.values()) == 1, (
            f"the missed press should have been the one try: {reasons}")
        assert not set(reasons) & set(ARM_MODEL_SKIPS), reasons
        mug_session.touch_config = dataclasses.replace(shipped, guided_max_tries=1,
                                                       guided_max_candidates=2)
        result, reasons = mug_session.touch_suggested(
            np.stack([below, below, good.target_point]), np.stack([up, up, good.target_normal]),
            np.full(3, 0.001))
        assert result is None and sum(reasons.values()) == 2, (
            f"only guided_max_candidates targets should be considered: {reasons}")
    finally:
        mug_session.touch_config, mug_session.sampler.config = shipped, sampling
    with pytest.raises(ValueError, match="guided_max_candidates"):
        dataclasses.replace(shipped, guided_max_tries=8, guided_max_candidates=4)


def test_suggestions_respect_the_table_and_the_touched_patches(mug_session) -> None:
    from touchsdf_perception.predictor import PatchPredictor
    from touchsdf_recon.reconstructor import Reconstructor

    recon = Reconstructor()
    recon.set_object(mug_session.placement.pose, mug_session.placement.scale)
    with pytest.raises(ValueError, match="nothing fitted"):
        recon.suggest_touches()
    predictor = PatchPredictor("analytic")
    for touch in _random_touches(mug_session, 4):
        patch = predictor.predict(touch.penetration_map[None], touch.sensor_pose[None])[0]
        recon.add_patch(touch.touch_id, patch.points_world, patch.normals_world)
    recon.fit()
    cfg = recon.config.active_touch
    suggestion = recon.suggest_touches(8)
    assert 1 <= len(suggestion.points) <= 8 and suggestion.num_touches == 4
    assert np.all(np.diff(suggestion.scores) <= 1e-9), "best first"
    assert (suggestion.points[:, 2] >= cfg.min_height_m - 1e-9).all()
    assert (suggestion.normals[:, 2] >= cfg.min_normal_z - 1e-9).all()
    np.testing.assert_allclose(np.linalg.norm(suggestion.normals, axis=1), 1.0, atol=1e-6)
    touched = np.concatenate([recon.to_world_told(p.points) for p in recon.patches.values()])
    gaps = np.linalg.norm(suggestion.points[:, None] - touched[None], axis=2).min(axis=1)
    assert (gaps > cfg.min_separation_m).all(), f"a suggestion on a touched patch: {gaps}"
    apart = np.linalg.norm(suggestion.points[:, None] - suggestion.points[None], axis=2)
    assert (apart[~np.eye(len(apart), dtype=bool)] >= cfg.suggestion_spacing_m - 1e-9).all()
    # the suggestions lie on the predicted surface, near the true object (within its box)
    pose, scale = recon.placement()
    local = (suggestion.points - pose[:3, 3]) @ pose[:3, :3] / scale
    assert (np.abs(local) <= 1.0).all()
    assert (suggestion.surface_std_m > 0).all() and suggestion.time_s < 30
    # the pool's stages say how many candidates each left, each no more than the one before
    pool = suggestion.pool
    assert list(pool) == list(POOL_STAGES), pool
    assert pool["offered"] == len(suggestion.points), pool
    counts = list(pool.values())
    assert all(a >= b for a, b in zip(counts, counts[1:], strict=False)) and counts[0] > 0, pool
    # judged by the sensor's geometry instead (table_clearance_m, the height test off): the
    # sensor pressing each suggestion along its normal stays clear of the table (which points
    # that lets through is tests/test_tactip.py's lowest_z_at_contact test)
    recon.config = dataclasses.replace(recon.config, active_touch=dataclasses.replace(
        cfg, min_height_m=0.0, table_clearance_m=0.001))
    by_sensor = recon.suggest_touches(64)
    lowest = recon.sensor.lowest_z_at_contact(by_sensor.points, by_sensor.normals)
    assert (lowest >= 0.001 - 1e-9).all(), f"the sensor would enter the table: {lowest.min()}"
    assert by_sensor.pool["placeable"] > 0, by_sensor.pool


def test_every_nth_active_touch_can_be_random(mug_session) -> None:
    saved = mug_session.touch_config, mug_session.next_touch_id
    try:
        mug_session.touch_config = dataclasses.replace(saved[0], active_random_every=3)
        pattern = []
        for n in range(7):
            mug_session.next_touch_id = n
            pattern.append(mug_session.wants_random())
        assert pattern == [False, False, True, False, False, True, False], pattern
        mug_session.touch_config = dataclasses.replace(saved[0], active_random_every=0)
        assert not mug_session.wants_random()
    finally:
        mug_session.touch_config, mug_session.next_touch_id = saved
    from touchsdf_sim.touch import TouchConfig

    with pytest.raises(ValueError, match="active_random_every"):
        TouchConfig(active_random_every=-1)


class Shell(torch.nn.Module):
    """A hollow ball: wall between radii 0.21 and 0.29 (normalised; 42-58 mm at 0.2 m)."""

    class config:  # noqa: N801
        latent_size = 1

    def forward(self, xyz: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return (xyz.norm(dim=1) - 0.25).abs() - 0.04


def test_only_presses_that_fit_the_predicted_shape_are_approachable() -> None:
    """Outside a hollow ball the sensor comes in freely; on its inner wall the sensor body would
    have to pass through the far wall."""
    from touchsdf_recon.active_touch import approachable

    config = ActiveTouchConfig()
    dirs = _on_sphere(DIRECTIONS[4], 10, 0.2, 0) / 0.5
    outer, inner = 0.29 * dirs, 0.21 * dirs
    z = torch.zeros(1)
    assert approachable(Shell(), z, outer, dirs, config, scale_m=0.2).all()
    assert not approachable(Shell(), z, inner, -dirs, config, scale_m=0.2).any()


class Bead(torch.nn.Module):
    """A ball of radius 0.03 (6 mm at 0.2 m): too curved to hold a 6 mm patch."""

    class config:  # noqa: N801
        latent_size = 1

    def forward(self, xyz: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return xyz.norm(dim=1) - 0.03


def test_held_up_is_tested_per_candidate_where_asked() -> None:
    """On a bead the sensor comes in freely but the patch is not held up (the surface falls away
    more than 1 mm within the patch), so only the approach may admit it: a per-candidate mask
    (ActiveTouchConfig.top_normal_z, candidates pressed from above) exempts those it names."""
    from touchsdf_recon.active_touch import approachable

    config, z = ActiveTouchConfig(), torch.zeros(1)
    top = np.array([[0.0, 0.03, 0.0], [0.0, 0.03, 0.0]])
    up = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    assert not approachable(Bead(), z, top, up, config, scale_m=0.2).any(), \
        "a 6 mm bead should not hold up a 6 mm patch"
    assert approachable(Bead(), z, top, up, config, scale_m=0.2, held_up=False).all()
    mask = approachable(Bead(), z, top, up, config, scale_m=0.2, held_up=np.array([True, False]))
    assert mask.tolist() == [False, True], mask
    for bad in (0.0, 1.5, -0.5):
        with pytest.raises(ValueError, match="top_normal_z"):
            ActiveTouchConfig(top_normal_z=bad)
    with pytest.raises(ValueError, match="top_radius_m"):
        ActiveTouchConfig(top_normal_z=0.9, top_radius_m=0.0)


def test_the_committee_is_the_other_fits_that_still_explain_the_touches() -> None:
    """After a multi-start fit the Reconstructor keeps the starts it did not choose; the active
    decision uses those whose loss on the current samples is within committee_loss_ratio of
    the fit's, and not a code that explains nothing."""
    from test_cold_restarts import SHORT_FIT, _patches
    from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
    from touchsdf_recon.touch_suggestions import committee_members

    config = dataclasses.replace(ReconConfig.from_yaml(), fit_overrides=SHORT_FIT)
    recon = Reconstructor(config)
    recon.set_object(np.eye(4), 1.0)
    for i, (points, normals) in enumerate(_patches("mug:1003", 3)):
        recon.add_patch(i, points, normals)
    recon.fit()  # the first fit: the mean code and 3 training codes, one kept
    assert len(recon.committee) == 3, "the 3 starts not chosen"
    assert all(not torch.equal(z, recon.latent) for z in recon.committee)
    rng = np.random.default_rng(0)
    kept = committee_members(recon, rng)
    assert all(any(z is m for m in recon.committee) for z in kept)
    everyone = dataclasses.replace(config, active_touch=dataclasses.replace(
        config.active_touch, committee_loss_ratio=1e9))
    recon.config = everyone
    assert len(committee_members(recon, rng)) == 3, "no limit: every member"
    recon.config = config
    recon.committee = [torch.full_like(recon.mean_latent, 0.5)]  # explains no touch
    assert committee_members(recon, rng) == [], "a code far off the touches is left out"
    recon.reset()
    assert recon.committee == []
