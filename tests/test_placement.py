"""Placement from touch: the told-placement error model and the joint placement + latent fit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
import trimesh
from touchsdf_objects.objects import load_object
from touchsdf_recon.latent_fit import FitCancelledError, FitConfig
from touchsdf_recon.placement import (
    Hypothesis,
    PlacementConfig,
    StartSamples,
    best_starts,
    box_probes,
    fit_placement,
    fresh_hypotheses,
    horizontal_axes,
    matched_codes,
    registered_offsets,
    surface_measures,
    touch_axis_centre,
    yaw_spread_deg,
)
from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
from touchsdf_sim.placement_prior import PlacementError, placement_error_of, told_placement
from touchsdf_sim.scene import SceneConfig, placement_pose

SCALE_M = 0.2


def _placed(spec: str) -> tuple[object, np.ndarray]:
    obj = load_object(spec)
    config = dataclasses.replace(SceneConfig(), object_scale=SCALE_M)
    return obj, placement_pose(obj.vertices, config)


def _world_surface(obj, pose: np.ndarray, n: int, seed: int = 0):
    mesh = trimesh.Trimesh(obj.vertices, obj.faces, process=False)
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    world = SCALE_M * np.asarray(points) @ pose[:3, :3].T + pose[:3, 3]
    return world, np.asarray(mesh.face_normals[faces]) @ pose[:3, :3].T


def _near_surface(obj, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """400 surface points of ``obj`` and the same points 0.02 out and in along the normal, in its
    normalised frame, with their SDF (0, 0.02, -0.02)."""
    mesh = trimesh.Trimesh(obj.vertices, obj.faces, process=False)
    surface, faces = trimesh.sample.sample_surface(mesh, 400, seed=seed)
    normals = np.asarray(mesh.face_normals[faces])
    offsets = np.repeat([0.0, 0.02, -0.02], 400)
    return np.tile(surface, (3, 1)) + offsets[:, None] * np.tile(normals, (3, 1)), offsets


# ------------------------------------------------------------------------- told placement
def test_placement_error_parses_and_refuses_nonsense() -> None:
    e = PlacementError.parse("0.02,0.2,any,10")
    assert (e.position_m, e.scale_frac, e.yaw_deg, e.tilt_deg) == (0.02, 0.2, None, 10.0)
    assert PlacementError.parse("none").is_zero and e.label() == "0.02,0.2,any,10"
    assert PlacementError().label() == "none", "no error reads back as none"
    for bad in ("0.02,0.2", "a,b,c,d", "0.01,1.5,0,0", "0.01,0.1,0,60", "-1,0,0,0"):
        with pytest.raises(ValueError):
            PlacementError.parse(bad)


def test_told_placement_has_the_drawn_error_and_keeps_the_object_on_the_table() -> None:
    obj, pose = _placed("mug:1003")
    error = PlacementError(0.02, 0.2, 30.0, 0.0)
    told, told_scale = told_placement(pose, SCALE_M, error, 3, "mug:1003")
    off = placement_error_of(told, told_scale, pose, SCALE_M)
    assert abs(off["placement_scale_error_pct"]) == pytest.approx(20.0)
    assert off["placement_yaw_error_deg"] == pytest.approx(30.0, abs=1e-6)
    assert off["placement_tilt_error_deg"] == pytest.approx(0.0, abs=1e-6)
    horizontal = np.linalg.norm(told[:2, 3] - pose[:2, 3])
    assert horizontal == pytest.approx(0.02)
    # the object's bottom at the told size and centre height stays on the table (z = 0)
    told_bottom = (told_scale * obj.vertices @ told[:3, :3].T + told[:3, 3])[:, 2].min()
    assert abs(told_bottom) < 1e-9, f"told placement floats or sinks: bottom at {told_bottom} m"
    same, same_scale = told_placement(pose, SCALE_M, PlacementError(), 3, "mug:1003")
    assert np.array_equal(same, pose) and same_scale == SCALE_M
    again = told_placement(pose, SCALE_M, error, 3, "mug:1003")
    assert np.array_equal(again[0], told), "the same seed must tell the same placement"


def test_objects_evaluated_with_one_seed_are_told_different_errors() -> None:
    """The draw depends on the object too: one seed over many objects must not tell every
    object the same yaw, direction and sign of the size error (a table of one draw)."""
    _, pose = _placed("mug:1003")
    error = PlacementError(0.02, 0.2, None, 0.0)
    drawn = [placement_error_of(*told_placement(pose, SCALE_M, error, 0, f"mug:{i}"), pose,
                                SCALE_M) for i in range(1000, 1012)]
    yaws = {round(d["placement_yaw_error_deg"], 3) for d in drawn}
    signs = {np.sign(d["placement_scale_error_pct"]) for d in drawn}
    assert len(yaws) == len(drawn), f"12 objects, one seed: only {len(yaws)} distinct told yaws"
    assert signs == {-1.0, 1.0}, f"12 objects, one seed: size error signs {signs}, want both"


def test_yaw_spread_counts_only_hypotheses_nearly_as_good_as_the_best() -> None:
    z = torch.zeros(4)
    hyps = [Hypothesis(z, yaw=0.0, loss=1.0), Hypothesis(z, yaw=math.radians(350), loss=1.2),
            Hypothesis(z, yaw=math.pi, loss=5.0)]
    assert yaw_spread_deg(hyps) == pytest.approx(10.0)
    assert yaw_spread_deg(hyps[:1]) == 0.0


def test_placement_config_refuses_nonsense() -> None:
    for bad in ({"mode": "guess"}, {"yaw_hypotheses": 0}, {"scale_hypotheses": ()},
                {"scale_hypotheses": (3.0,)}, {"max_tilt_deg": 90.0}, {"lr_rotation": 0.0},
                {"code_starts": "best"}, {"code_points": 4}, {"offset_steps": 0},
                {"offset_range": 0.5}, {"register_iterations": -1}, {"fresh_keep": -1},
                {"polish_iterations": -1}, {"offset_centre": "guess"},
                {"offset_centre": "shape_axis", "code_starts": "mean"},
                {"area_exponent": -1.0}, {"untouched_weight": -0.5}, {"untouched_probes": 8},
                {"untouched_radius": 0.0}, {"anchor_weight": -1e-3},
                {"told_code_starts": -1}):
        with pytest.raises(ValueError):
            PlacementConfig(**bad)


def _wall_points(arc_deg: float, centre: np.ndarray, radius: float = 0.2, n: int = 400,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on a vertical cylinder (+y up) over ``arc_deg`` of its
    circumference, 0.5 mm of noise, plus as many points of a flat top (normal +y)."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, math.radians(arc_deg), n)
    nrm = np.stack([np.cos(phi), np.zeros(n), np.sin(phi)], axis=1)
    pts = centre + radius * nrm + np.c_[np.zeros(n), rng.uniform(-0.3, 0.3, n), np.zeros(n)]
    pts += rng.normal(0, 0.0025, pts.shape)
    top = np.c_[rng.uniform(-0.4, 0.4, n), np.full(n, 0.3), rng.uniform(-0.4, 0.4, n)]
    return (np.concatenate([pts, top]),
            np.concatenate([nrm, np.tile([0.0, 1.0, 0.0], (n, 1))]))


@pytest.mark.parametrize("arc_deg", [150.0, 360.0])
def test_the_axis_of_touched_walls_is_found_along_the_table(arc_deg: float) -> None:
    """A cylinder's wall touched over 150 or 360 degrees, its top too (which must not count):
    the centre along the table within 0.005 (1 mm at 0.2 m), nothing along the up axis."""
    centre = np.array([0.07, 0.0, -0.04])
    points, normals = _wall_points(arc_deg, centre + [0, 0.1, 0])
    found = touch_axis_centre(points, normals, np.array([0.0, 1.0, 0.0]))
    assert found is not None, f"{arc_deg} deg of wall gave no axis"
    assert abs(found[1]) < 1e-9, f"the axis centre {found} moved along up"
    assert np.abs(found - centre).max() < 0.005, f"axis centre {found}, truth {centre}"


def test_one_wall_or_a_top_alone_places_no_axis() -> None:
    up = np.array([0.0, 1.0, 0.0])
    points, normals = _wall_points(90.0, np.zeros(3))
    assert touch_axis_centre(points, normals, up) is None, "90 deg of wall placed an axis"
    top = normals[:, 1] > 0.9
    assert touch_axis_centre(points[top], normals[top], up) is None, "a top has no wall"


def test_the_offset_grid_is_centred_where_it_is_told(estimating_recon) -> None:
    """With a centre, every start's offset lies within offset_range of it (not of the told
    centre): the grid moved, the table height kept."""
    recon = estimating_recon
    obj, pose = _placed("mug:0")
    recon.set_object(pose, SCALE_M)
    up = recon.up_normalised()
    a, b = horizontal_axes(up)
    points, offsets = _near_surface(obj, seed=1)
    samples = StartSamples.pick(points, offsets, up, subset=128)
    config = dataclasses.replace(recon.config.placement, offset_steps=3, offset_range=0.05)
    centre = 0.2 * a + 0.1 * b
    plain, = registered_offsets(recon.decoder, samples, [Hypothesis(recon.mean_latent)],
                                recon.table_level(), config, recon.fit_config)
    moved, = registered_offsets(recon.decoder, samples, [Hypothesis(recon.mean_latent)],
                                recon.table_level(), config, recon.fit_config, centre)
    along = moved.delta - moved.delta @ up * up
    assert np.abs(along - centre).max() <= 0.05 + 1e-9, f"offset {along} not near {centre}"
    assert moved.delta @ up == pytest.approx(plain.delta @ up), "the table height changed"


# ------------------------------------------------------------------------- the joint fit
@pytest.fixture(scope="module")
def estimating_recon() -> Reconstructor:
    torch.set_num_threads(1)
    config = ReconConfig.from_yaml()
    config = dataclasses.replace(config, num_threads=1, placement=dataclasses.replace(
        config.placement, mode="estimate"))
    return Reconstructor(config)


def _starts_of_a_bottle_search(base: Reconstructor, monkeypatch: pytest.MonkeyPatch,
                               code_axes: np.ndarray | None = None, **placement):
    """The fresh starts of a search (fit_placement stopped before it fits) on a training
    bottle touched all over, told 2 cm off along the table, ``placement`` overrides; with the
    recon, the up axis and the bottle's true centre along the table (told normalised frame)."""
    import touchsdf_recon.reconstructor as reconstructor_module

    recon = Reconstructor(dataclasses.replace(base.config, placement=dataclasses.replace(
        base.config.placement, **placement)))
    if code_axes is not None:
        recon._code_axes = code_axes
    obj, pose = _placed("bottle:0")
    told, told_scale = told_placement(pose, SCALE_M, PlacementError(0.02, 0.0, 0.0, 0.0), 1,
                                       "bottle:0")
    recon.set_object(told, told_scale)
    points, normals = _world_surface(obj, pose, 3000)
    recon.add_patch(0, points, normals)
    seen: list[list[Hypothesis]] = []

    class SeenError(Exception):
        pass

    def capture(decoder, points, sdf, up, starts, *args, **kwargs):
        seen.append(starts)
        raise SeenError

    monkeypatch.setattr(reconstructor_module, "fit_placement", capture)
    with pytest.raises(SeenError):
        recon.fit()
    up = recon.up_normalised()
    truth = told[:3, :3].T @ (pose[:3, 3] - told[:3, 3]) / told_scale  # told normalised frame
    assert np.linalg.norm(truth - truth @ up * up) > 0.09, "the told centre must be 2 cm off"
    return recon, seen[0], up, truth - truth @ up * up


def test_a_search_with_offset_centre_touches_starts_on_the_touched_walls_axis(
        estimating_recon, monkeypatch: pytest.MonkeyPatch) -> None:
    """With ``offset_centre: touches`` and no offset grid, every fresh start of the search
    stands on the bottle's axis (within 0.005, 1 mm at 0.2 m), not at the told centre."""
    _, starts, up, truth_along = _starts_of_a_bottle_search(
        estimating_recon, monkeypatch, offset_centre="touches", offset_steps=1)
    for h in starts:
        along = h.delta - h.delta @ up * up
        assert np.abs(along - truth_along).max() < 0.005, (
            f"a start at {along} along the table, the bottle's axis at {truth_along}")


def test_a_search_with_told_code_starts_also_starts_the_known_placements_own_codes(
        estimating_recon, monkeypatch: pytest.MonkeyPatch) -> None:
    """``told_code_starts: 2`` adds 3 starts to the 8 yaws x 1 size: the mean code and the 2
    training codes that best explain the samples, each at the told placement itself (yaw 0,
    the told size and centre)."""
    recon, starts, _, _ = _starts_of_a_bottle_search(
        estimating_recon, monkeypatch, scale_hypotheses=(1.0,), offset_steps=1,
        told_code_starts=2)
    assert len(starts) == 8 + 3, f"{len(starts)} starts, expected 8 yaws + 3 told-code starts"
    told = starts[8:]
    points, sdf, _ = recon.all_samples()
    expected = [recon.mean_latent, *recon.best_training_codes(points, sdf, 2)]
    for h, code in zip(told, expected, strict=True):
        assert torch.allclose(h.latent, code.float()), "a told-code start has another code"
        assert h.yaw == 0.0 and h.log_scale == 0.0 and not h.delta.any(), (
            f"a told-code start is not at the told placement: yaw {h.yaw}, log size "
            f"{h.log_scale}, offset {h.delta}")


def test_a_search_with_offset_centre_shape_axis_stands_each_start_by_its_own_axis(
        estimating_recon, monkeypatch: pytest.MonkeyPatch) -> None:
    """With ``offset_centre: shape_axis``, every training shape's axis said to be 0.06 along
    its object frame's +x from its box centre: each fresh start stands with that axis, turned
    to its yaw and scaled to its size, on the bottle's (within 0.005), so starts of different
    yaws stand at different places, all on the table."""
    axes = np.tile([0.06, 0.0, 0.0], (len(estimating_recon.training_latents), 1))
    recon, starts, up, truth_along = _starts_of_a_bottle_search(
        estimating_recon, monkeypatch, axes, offset_centre="shape_axis", offset_steps=1)
    level = recon.table_level()
    for h in starts:
        m = h.matrix(up)
        axis = m[:3, :3] @ np.array([0.06, 0.0, 0.0]) + m[:3, 3]
        assert np.abs((axis - axis @ up * up) - truth_along).max() < 0.005, (
            f"a start's own axis at {axis}, the bottle's at {truth_along}")
        sigma = math.exp(h.log_scale)
        assert h.delta @ up == pytest.approx((1 - sigma) * level, abs=1e-6), (
            "a start does not stand on the table at its size")
    spread = np.ptp(np.stack([h.delta for h in starts]), axis=0)
    assert spread.max() > 0.1, "starts of different yaws should stand at different places"


def test_the_placement_in_use_is_the_told_one_composed_with_the_best_hypothesis(
        estimating_recon) -> None:
    recon = estimating_recon
    _, pose = _placed("mug:0")
    recon.set_object(pose, SCALE_M)
    assert np.array_equal(recon.placement()[0], pose), "before a fit: the told placement"
    recon.hypotheses = [Hypothesis(recon.mean_latent, delta=np.array([0.1, -0.05, 0.02]),
                                   yaw=0.3, log_scale=math.log(1.1))]
    est_pose, est_scale = recon.placement()
    v = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 3))
    rel = recon.hypotheses[0].matrix(recon.up_normalised())
    via_told = (SCALE_M * (v @ rel[:3, :3].T + rel[:3, 3])) @ pose[:3, :3].T + pose[:3, 3]
    assert est_scale == pytest.approx(1.1 * SCALE_M)
    assert np.allclose(recon.to_world(v), via_told, atol=1e-9)
    assert np.allclose(est_pose[:3, :3] @ est_pose[:3, :3].T, np.eye(3), atol=1e-9)


def test_a_wrong_yaw_size_and_position_are_found_from_touches_of_a_known_shape(
        estimating_recon) -> None:
    """Whole-surface points of a training mug, told 2 cm off, 10 % too large and turned 90
    degrees: the search finds the handle's side, the size and the centre."""
    recon = estimating_recon
    obj, pose = _placed("mug:0")
    told, told_scale = told_placement(pose, SCALE_M, PlacementError(0.02, 0.1, 90.0, 0.0), 1,
                                       "mug:0")
    before = placement_error_of(told, told_scale, pose, SCALE_M)
    assert before["placement_yaw_error_deg"] == pytest.approx(90.0)
    recon.set_object(told, told_scale)
    points, normals = _world_surface(obj, pose, 3000)
    recon.add_patch(0, points, normals)
    fit = recon.fit()
    after = placement_error_of(*recon.placement(), pose, SCALE_M)
    assert fit.result.iterations > 0 and len(recon.hypotheses) == recon.config.placement.survivors
    assert after["placement_yaw_error_deg"] < 10.0, f"yaw not found: {after}"
    assert abs(after["placement_scale_error_pct"]) < 5.0, f"size not found: {after}"
    assert after["placement_position_error_mm"] < 6.0, f"centre not found: {after}"
    # the mesh in the world, seen from the true frame, is the mug
    from touchsdf_recon.metrics import mesh_metrics

    mesh = recon.mesh(resolution=64)
    true_frame = (recon.to_world(mesh.vertices) - pose[:3, 3]) @ pose[:3, :3] / SCALE_M
    m = mesh_metrics(true_frame, mesh.faces, obj.vertices, obj.faces, 0)
    assert m["fscore_1pct"] > 0.6, f"F@1% {m['fscore_1pct']:.3f} in the true frame"


def test_a_placement_search_asked_to_stop_ends_and_leaves_the_fit_state_as_it_was() -> None:
    config = ReconConfig.from_yaml()
    recon = Reconstructor(dataclasses.replace(config, num_threads=1, placement=dataclasses.replace(
        config.placement, mode="estimate")))
    obj, pose = _placed("mug:0")
    recon.set_object(pose, SCALE_M)
    recon.add_patch(0, *_world_surface(obj, pose, 500))
    recon.request_stop()
    with pytest.raises(FitCancelledError):
        recon.fit()
    assert recon.last_fit is None and recon.latent is None and not recon.hypotheses
    assert recon.searched_at == 0, "a cancelled search must not count as the search at 1 touch"


def test_each_fresh_hypothesis_starts_from_the_training_code_that_fits_its_own_frame(
        estimating_recon) -> None:
    """Surface and near-surface samples of training mug:0 turned 90 degrees about the up axis
    and 15 % larger: the hypothesis at that yaw and size picks mug:0's own code; the one at the
    opposite yaw (handle on the other side) does not."""
    recon = estimating_recon
    obj, _ = _placed("mug:0")
    object_points, offsets = _near_surface(obj, seed=0)
    up = recon.up_normalised()
    yaw, sigma = math.pi / 2, 1.15
    truth = Hypothesis(recon.mean_latent, yaw=yaw, log_scale=math.log(sigma))
    rel = truth.matrix(up)
    told_points = object_points @ rel[:3, :3].T + rel[:3, 3]
    told_sdf = sigma * offsets
    config = dataclasses.replace(recon.config.placement, yaw_hypotheses=4,
                                 scale_hypotheses=(1.0, 1.15))
    fresh = fresh_hypotheses(config, recon.mean_latent)
    assert len(fresh) == 8 and all(torch.equal(h.latent, recon.mean_latent) for h in fresh)
    samples = StartSamples.pick(told_points, told_sdf, up, subset=256)
    codes = matched_codes(recon.decoder, recon.training_latents, samples, fresh,
                          recon.fit_config)
    own = recon.training_latents[recon.training_object_ids.index("mug:0")]
    at_truth = [i for i, h in enumerate(fresh)
                if abs(h.yaw - yaw) < 1e-9 and abs(math.exp(h.log_scale) - sigma) < 1e-9]
    assert len(at_truth) == 1
    picked = recon.training_object_ids[
        int(torch.cdist(codes[at_truth[0]][None], recon.training_latents).argmin())]
    assert torch.equal(codes[at_truth[0]], own), (
        f"at the true yaw and size the picked code is {picked}'s, not mug:0's")
    opposite = [i for i, h in enumerate(fresh) if abs(h.yaw - yaw - math.pi) < 1e-9
                and abs(math.exp(h.log_scale) - sigma) < 1e-9]
    assert not torch.equal(codes[opposite[0]], own), "the pick does not depend on the yaw"
    assert len(codes) == len(fresh)


def test_a_fresh_start_stands_on_the_table_at_its_size_and_finds_a_told_centre_2cm_off(
        estimating_recon) -> None:
    """Samples of training mug:0 (its own code) standing on the table, told 1.6 cm off along
    the table: the offset grid moves the start back to within a grid step of the truth, and a
    start 18 % larger is lifted so that its bottom stays on the table."""
    recon = estimating_recon
    obj, pose = _placed("mug:0")
    recon.set_object(pose, SCALE_M)
    level = recon.table_level()
    up = recon.up_normalised()
    assert (obj.vertices @ up).min() == pytest.approx(level, abs=1e-6), "mug:0 on the table"
    points, offsets = _near_surface(obj, seed=1)
    a, b = horizontal_axes(up)
    told_off = 0.06 * a - 0.05 * b  # where the truth is, seen from the told centre
    samples = StartSamples.pick(points + told_off, offsets, up, subset=256)
    own = recon.training_latents[recon.training_object_ids.index("mug:0")]
    config = dataclasses.replace(recon.config.placement, offset_steps=5, offset_range=0.1)
    start, larger = registered_offsets(
        recon.decoder, samples, [Hypothesis(own), Hypothesis(own, log_scale=math.log(1.18))],
        level, config, recon.fit_config)
    assert np.abs(start.delta - told_off).max() <= 0.025 + 1e-9, (
        f"offset {start.delta} not within half a grid step (0.025) of {told_off}")
    lifted = (larger.delta - start.delta) @ up
    assert lifted == pytest.approx(-0.18 * level, abs=0.03), (
        f"the 18 % larger start moved {lifted:.3f} up, expected {-0.18 * level:.3f}")


def test_the_fresh_starts_kept_are_those_whose_forward_loss_is_lowest(estimating_recon) -> None:
    """Samples of training mug:0 turned 90 degrees and 15 % larger, 4 yaws x 2 sizes all from
    mug:0's own code: keeping 1 keeps the start at the true yaw and size, keeping 3 keeps it
    among 3 in their given order, keeping 1 per yaw keeps one size of each yaw (the true one at
    the true yaw), and a start already scored keeps its score."""
    recon = estimating_recon
    obj, _ = _placed("mug:0")
    object_points, offsets = _near_surface(obj, seed=2)
    up = recon.up_normalised()
    own = recon.training_latents[recon.training_object_ids.index("mug:0")]
    rel = Hypothesis(own, yaw=math.pi / 2, log_scale=math.log(1.15)).matrix(up)
    samples = StartSamples.pick(object_points @ rel[:3, :3].T + rel[:3, 3], 1.15 * offsets, up,
                                subset=256)
    config = dataclasses.replace(recon.config.placement, yaw_hypotheses=4,
                                 scale_hypotheses=(1.0, 1.15))
    starts = fresh_hypotheses(config, own)
    truth = next(i for i, h in enumerate(starts) if abs(h.yaw - math.pi / 2) < 1e-9
                 and abs(math.exp(h.log_scale) - 1.15) < 1e-9)
    (best,) = best_starts(recon.decoder, samples, starts, 1, recon.fit_config)
    assert best is starts[truth], (
        f"kept yaw {math.degrees(best.yaw):.0f} deg x {math.exp(best.log_scale):.2f}, "
        "not the true 90 deg x 1.15")
    three = best_starts(recon.decoder, samples, starts, 3, recon.fit_config)
    order = [next(i for i, s in enumerate(starts) if s is h) for h in three]
    assert truth in order and order == sorted(order), f"kept {order}, truth {truth}"
    per_yaw = best_starts(recon.decoder, samples, starts, 1, recon.fit_config, per_yaw=True)
    assert sorted(h.yaw for h in per_yaw) == sorted({h.yaw for h in starts}), (
        "per yaw, one size of each yaw must be kept")
    assert any(h is starts[truth] for h in per_yaw), "the true size lost at its own yaw"
    every = best_starts(recon.decoder, samples, starts, 0, recon.fit_config)
    assert [id(h) for h in every] == [id(h) for h in starts], "keep 0 must keep every start"
    scored = [dataclasses.replace(h, loss=-1.0) if i == 0 else h for i, h in enumerate(starts)]
    kept = best_starts(recon.decoder, samples, scored, 2, recon.fit_config)
    assert kept[0] is scored[0] and kept[1] is scored[truth], "a given score was recomputed"


class _AnalyticDecoder(torch.nn.Module):
    """SDF of a sphere (``shape`` "sphere", radius ``a``), a hollow ball (``shape`` "hollow",
    outer radius ``a``, wall ``b``) or an upright can (radius ``a``, half height ``b``, axis +y)
    in the object frame, for K hypotheses at once; the code has no effect (the tests below rank
    hypotheses by their placement alone)."""

    def __init__(self, shape: str, a: float, b: float = 0.0):
        super().__init__()
        self.shape, self.a, self.b = shape, a, b
        self.anchor = torch.nn.Parameter(torch.zeros(1))  # a module with a parameter, frozen

    def forward(self, q: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        code = 0.0 * latent.sum(dim=-1, keepdim=True)  # keeps the graph, changes nothing
        if self.shape == "sphere":
            return q.norm(dim=-1) - self.a + code
        if self.shape == "hollow":
            return (q.norm(dim=-1) - (self.a - self.b / 2)).abs() - self.b / 2 + code
        radial = torch.linalg.norm(q[..., [0, 2]], dim=-1) - self.a
        return torch.maximum(radial, q[..., 1].abs() - self.b) + code


def _probes(n: int, seed: int = 0) -> torch.Tensor:
    return box_probes(n, torch.Generator().manual_seed(seed))


def _pose(log_scales: list[float], delta_y: list[float] | None = None) -> list[torch.Tensor]:
    k = len(log_scales)
    delta = torch.zeros(k, 3)
    delta[:, 1] = torch.as_tensor(delta_y or [0.0] * k)
    return [delta, torch.zeros(k), torch.zeros(k, 2), torch.as_tensor(log_scales)]


def test_surface_measures_find_a_spheres_area_and_the_share_of_it_far_from_the_touches(
) -> None:
    """A sphere of radius 0.4 at sizes 1 and 1.5: the outer area found from the probes' hull
    is 4 pi r^2 sigma^2 within 10 %, and a hollow ball's the same as the solid one's (its
    inner surface does not count); touches covering all of it leave none of it far from them,
    touches of its top cap alone leave its lower part far."""
    decoder, up = _AnalyticDecoder("sphere", 0.4), torch.tensor([0.0, 1.0, 0.0])
    latent = torch.zeros(2, 4)
    pose = _pose([0.0, math.log(1.5)])
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    on_sphere = torch.as_tensor(0.4 * d / np.linalg.norm(d, axis=1, keepdims=True)).float()
    area, frac = surface_measures(decoder, latent, pose, up, _probes(40000), on_sphere * 1.0,
                                  shell=0.02, radius=0.15)
    expected = 4 * math.pi * 0.4 ** 2 * torch.tensor([1.0, 1.5 ** 2])
    assert torch.allclose(area, expected, rtol=0.1), f"areas {area} against {expected}"
    assert frac[0] < 0.01, f"{frac[0]:.3f} of a fully touched sphere counted as untouched"
    hollow, _ = surface_measures(_AnalyticDecoder("hollow", 0.4, 0.08), latent, pose, up,
                                 _probes(40000), on_sphere, shell=0.02, radius=0.15)
    assert torch.allclose(hollow, area, rtol=0.05), f"hollow ball {hollow}, solid {area}"
    nothing, _ = surface_measures(_AnalyticDecoder("sphere", -0.1), latent, pose, up,
                                  _probes(4000), on_sphere, shell=0.02, radius=0.15)
    assert torch.isinf(nothing).all(), f"a shape with no inside should rank last, got {nothing}"
    cap = on_sphere[on_sphere[:, 1] > 0.2]
    _, frac = surface_measures(decoder, latent, pose, up, _probes(40000), cap, shell=0.02,
                               radius=0.15)
    # size 1: the surface below y = 0.2 - 0.15 reaches no touch within 0.15 (a 0.44 share)
    assert 0.3 < frac[0] < 0.6, f"untouched share {frac[0]:.3f} of a sphere touched on its cap"
    assert frac[1] > frac[0], "the larger sphere should have more untouched surface"


@pytest.mark.parametrize("term,weight", [("area_exponent", 1.0), ("untouched_weight", 3.0)])
def test_of_two_placements_that_explain_the_touches_alike_the_smaller_surface_wins(
        term: str, weight: float) -> None:
    """Touches of a can's top face alone (up to 1 cm above it): the can at its size, and the
    same can 1.4x larger lowered so that its top lies 0.1 mm above the first's, explain them
    almost equally, the larger slightly better (2 %). Nothing moves (step sizes ~0): ranked by
    loss the larger comes first; by the size principle (its area, or its untouched share:
    0.90 against 0.83) the true size does, and Hypothesis.loss stays the fit loss."""
    decoder, up = _AnalyticDecoder("can", 0.3, 0.2), np.array([0.0, 1.0, 0.0])
    rng = np.random.default_rng(1)
    r, t = 0.14 * np.sqrt(rng.random(600)), 2 * np.pi * rng.random(600)
    top = np.stack([r * np.cos(t), 0.2 + rng.uniform(0.0, 0.01, 600), r * np.sin(t)], axis=1)
    larger = Hypothesis(torch.zeros(4), log_scale=math.log(1.4),
                        delta=np.array([0.0, -0.08 + 0.0001, 0.0]))
    true = Hypothesis(torch.zeros(4))
    still = dict(lr_latent=1e-12, lr_translation=1e-12, lr_rotation=1e-12, lr_log_scale=1e-12)
    for weighted in (False, True):
        off = dict(area_exponent=0.0, untouched_weight=0.0)  # the ranking by loss alone
        config = PlacementConfig(mode="estimate", survivors=2, window=5, search_iterations=5,
                                 **still, **{**off, **({term: weight} if weighted else {})})
        fit = fit_placement(decoder, top, np.zeros(600), up, [true, larger], config,
                            FitConfig(), iterations=5)
        sizes = [round(math.exp(h.log_scale), 2) for h in fit.hypotheses]
        assert sizes == ([1.0, 1.4] if weighted else [1.4, 1.0]), (
            f"{term} {'on' if weighted else 'off'}: ranked sizes {sizes}")
        losses = {round(math.exp(h.log_scale), 2): h.loss for h in fit.hypotheses}
        assert losses[1.4] < losses[1.0] < 1.05 * losses[1.4], (
            f"Hypothesis.loss should stay the fit loss (the larger's slightly lower): {losses}")


def test_a_polished_search_ends_lower_and_counts_its_iterations() -> None:
    """Touches of training mug:0 told 1 cm off: the same search with 60 polishing iterations
    after it ends at a lower loss than without (the polish starts where the search ended: the
    same seed, the same starts), and the fit reports both phases' iterations."""
    obj, pose = _placed("mug:0")
    told, told_scale = told_placement(pose, SCALE_M, PlacementError(0.01, 0.05, 0.0, 0.0), 3,
                                       "mug:0")
    points, normals = _world_surface(obj, pose, 2000, seed=3)
    results = {}
    for polish in (0, 60):
        config = ReconConfig.from_yaml()
        config = dataclasses.replace(config, num_threads=1, placement=dataclasses.replace(
            config.placement, mode="estimate", yaw_hypotheses=2, scale_hypotheses=(1.0,),
            search_iterations=60, polish_iterations=polish))
        recon = Reconstructor(config)
        recon.set_object(told, told_scale)
        recon.add_patch(0, points, normals)
        results[polish] = recon.fit().result
    assert results[60].iterations == results[0].iterations + 60, (
        f"iterations {results[60].iterations}, expected {results[0].iterations} + 60")
    assert results[60].loss < results[0].loss, (
        f"polished loss {results[60].loss:.6f} not below the search's {results[0].loss:.6f}")


@pytest.mark.parametrize("rematch_rungs", [1, 9])
def test_codes_restart_where_each_hypothesis_has_got_to_at_the_first_rungs_ends(
        estimating_recon, rematch_rungs: int) -> None:
    """8 starts halved to 2 in 3 rungs: at the end of the first ``rematch_rungs`` rungs (of the
    2 that are followed by another) every hypothesis left is handed to ``rematch`` at the
    placement it has reached, and goes on from the code it returns (held here by a latent step
    too small to move it)."""
    recon = estimating_recon
    obj, _ = _placed("mug:0")
    points, sdf = _near_surface(obj, seed=1)
    up = recon.up_normalised()
    config = dataclasses.replace(recon.config.placement, yaw_hypotheses=4,
                                 scale_hypotheses=(0.9, 1.1), survivors=2, search_iterations=60,
                                 rematch_rungs=rematch_rungs, lr_latent=1e-9,
                                 lr_latent_warm=1e-9, window=5)
    starts = fresh_hypotheses(config, recon.mean_latent)
    code = recon.training_latents[recon.training_object_ids.index("mug:0")]
    calls: list[list[Hypothesis]] = []

    def rematch(reached: list[Hypothesis]) -> list[torch.Tensor]:
        calls.append(reached)
        return [code.clone() for _ in reached]

    fit = fit_placement(recon.decoder, points, sdf, up, starts, config, recon.fit_config,
                        rematch=rematch)
    assert [len(c) for c in calls] == [4, 2][:rematch_rungs], (
        f"rematch called with {[len(c) for c in calls]} hypotheses")
    moved = [h for h in calls[0] if all(abs(h.yaw - s.yaw) > 1e-6 for s in starts)]
    assert moved, "rematch must see the placements reached, not the starts"
    for h in fit.hypotheses:
        assert torch.allclose(h.latent, code, atol=1e-5), "the survivors do not go on from the code"


@pytest.mark.parametrize("restart", ["better", "worse"])
def test_restarted_codes_compete_with_the_codes_they_replace(estimating_recon,
                                                             restart: str) -> None:
    """With rematch_compete the copies restarted at the first rung's end join the 4 hypotheses
    left (8 again), and the halving keeps whichever explain the samples better: the object's own
    training code wins over the mean code the starts hold, a wild code (10x the codes' spread,
    its regulariser alone larger than any fit loss) loses to it."""
    recon = estimating_recon
    obj, _ = _placed("mug:0")
    points, sdf = _near_surface(obj, seed=1)
    config = dataclasses.replace(recon.config.placement, yaw_hypotheses=4,
                                 scale_hypotheses=(0.9, 1.1), survivors=2, search_iterations=60,
                                 rematch_rungs=1, rematch_compete=True, lr_latent=1e-9,
                                 lr_latent_warm=1e-9, window=5)
    starts = fresh_hypotheses(config, recon.mean_latent)
    own = recon.training_latents[recon.training_object_ids.index("mug:0")]
    wild = recon.mean_latent + 10 * recon.training_latents.std(dim=0) * torch.randn(
        own.shape, generator=torch.Generator().manual_seed(0))
    code = own if restart == "better" else wild
    calls: list[int] = []

    def rematch(reached: list[Hypothesis]) -> list[torch.Tensor]:
        calls.append(len(reached))
        return [code.clone() for _ in reached]

    fit = fit_placement(recon.decoder, points, sdf, recon.up_normalised(), starts, config,
                        recon.fit_config, rematch=rematch)
    assert calls == [4], f"rematch called with {calls} hypotheses, expected once with 4"
    assert len(fit.hypotheses) == 2
    expected = own if restart == "better" else recon.mean_latent
    for h in fit.hypotheses:
        assert torch.allclose(h.latent, expected.float(), atol=1e-5), (
            f"a survivor's code is not the {'restarted' if restart == 'better' else 'start'} "
            f"code: the halving did not choose by loss between the copies and the originals")


def test_the_rung_observer_sees_every_start_then_each_rung_before_its_halving(
        estimating_recon) -> None:
    """8 starts halved to 2 in 3 rungs: the observer sees the 8 starts (rung 0), then 8, 4 and
    2 hypotheses with finite windowed losses, each descending from a start that was still there
    a rung before, and the last rung's are the fit's survivors."""
    recon = estimating_recon
    obj, _ = _placed("mug:0")
    points, sdf = _near_surface(obj, seed=1)
    config = dataclasses.replace(recon.config.placement, yaw_hypotheses=4,
                                 scale_hypotheses=(0.9, 1.1), survivors=2, search_iterations=30,
                                 window=5)
    starts = fresh_hypotheses(config, recon.mean_latent)
    seen: list[tuple[int, list[int], list[Hypothesis]]] = []
    fit = fit_placement(recon.decoder, points, sdf, recon.up_normalised(), starts, config,
                        recon.fit_config, on_rung=lambda *a: seen.append(a))
    assert [(r, len(o)) for r, o, _ in seen] == [(0, 8), (1, 8), (2, 4), (3, 2)], (
        f"(rung, hypotheses) seen: {[(r, len(o)) for r, o, _ in seen]}")
    assert seen[0][1] == list(range(8)) and all(
        a is b for a, b in zip(seen[0][2], starts, strict=True)), "rung 0 is not the starts"
    for (_, before, _), (rung, origins, hyps) in zip(seen, seen[1:], strict=False):
        assert set(origins) <= set(before), f"rung {rung} has hypotheses from gone starts"
        assert all(math.isfinite(h.loss) and h.loss > 0 for h in hyps), f"rung {rung} losses"
    last = {round(h.yaw, 6) for h in seen[-1][2]}
    assert {round(h.yaw, 6) for h in fit.hypotheses} == last, (
        "the survivors are not the last rung's hypotheses")


class _SizedSphereDecoder(torch.nn.Module):
    """A sphere whose radius is 0.3 + the code's first entry (object frame): the code and the
    placement's size explain a larger sphere equally well."""

    def __init__(self):
        super().__init__()
        self.frozen = torch.nn.Parameter(torch.zeros(1))

    def forward(self, q: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return q.norm(dim=-1) - (0.3 + latent[..., :1])


def test_the_code_anchor_holds_a_fresh_starts_shape_and_lets_warm_ones_be() -> None:
    """Touches of a sphere of radius 0.4, a start of radius 0.3 at size 1: the code or the
    size can grow it. Free, the code takes a large share; anchored to its start
    (anchor_weight), the code stays within a fifth of that drift and the size grows instead.
    A warm start (an earlier fit's survivor) is not anchored: the same fit with and without
    the anchor ends identically."""
    rng = np.random.default_rng(0)
    d = rng.normal(size=(800, 3))
    surface = 0.4 * d / np.linalg.norm(d, axis=1, keepdims=True)
    up, decoder = np.array([0.0, 1.0, 0.0]), _SizedSphereDecoder()
    drift, size = {}, {}
    for weight in (0.0, 3.0):
        config = PlacementConfig(mode="estimate", survivors=1, window=5, on_table=False,
                                 area_exponent=0.0, anchor_weight=weight, lr_latent=0.01,
                                 lr_log_scale=0.01)
        fit = fit_placement(decoder, surface, np.zeros(len(surface)), up,
                            [Hypothesis(torch.zeros(4))], config, FitConfig(), iterations=200)
        best = fit.hypotheses[0]
        drift[weight], size[weight] = float(best.latent[0].abs()), math.exp(best.log_scale)
        assert best.loss < 0.01, f"anchor {weight}: the sphere was not fitted (loss {best.loss})"
    assert drift[3.0] < 0.2 * drift[0.0], (
        f"code drift free {drift[0.0]:.4f}, anchored {drift[3.0]:.4f}")
    assert size[3.0] > size[0.0], f"anchored, the size should grow instead: {size}"
    ends = []
    for weight in (0.0, 3.0):
        config = PlacementConfig(mode="estimate", survivors=1, window=5, on_table=False,
                                 area_exponent=0.0, anchor_weight=weight)
        fit = fit_placement(decoder, surface, np.zeros(len(surface)), up,
                            [Hypothesis(torch.zeros(4), warm=True)], config, FitConfig(),
                            iterations=50)
        ends.append((fit.hypotheses[0].latent.clone(), fit.hypotheses[0].log_scale))
    assert torch.equal(ends[0][0], ends[1][0]) and ends[0][1] == ends[1][1], (
        "a warm start's fit changed with the anchor")


def test_known_placement_ignores_the_hypotheses() -> None:
    config = dataclasses.replace(ReconConfig.from_yaml(), num_threads=1)
    assert config.placement.mode == "known", "the shipped config keeps the told placement"
    recon = Reconstructor(config)
    _, pose = _placed("mug:0")
    recon.set_object(pose, SCALE_M)
    recon.hypotheses = [Hypothesis(recon.mean_latent, yaw=1.0)]
    assert np.array_equal(recon.placement()[0], pose)


def test_the_clis_refuse_a_bad_placement_error_with_one_line(capsys) -> None:
    from touchsdf_bringup import evaluate, reconstruct_object

    for main, extra in ((reconstruct_object.main, ["--object", "mug:1003", "--output", "/tmp/x"]),
                        (evaluate.main, ["--output", "/tmp/x"])):
        assert main([*extra, "--placement-error", "0.02,0.2"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "POS_M,SCALE_FRAC,YAW_DEG,TILT_DEG" in err[0], err
