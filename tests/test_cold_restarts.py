"""cold_restarts: a warm-started chain stuck in the wrong shape mode is replaced by a fit from
the mean code whenever the touch count has doubled, if that explains the touches better."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch
from touchsdf_objects.objects import load_object
from touchsdf_recon.reconstructor import ReconConfig, Reconstructor


def _patches(spec: str, count: int, seed: int = 0):
    import trimesh

    obj = load_object(spec)
    mesh = trimesh.Trimesh(obj.vertices, obj.faces, process=False)
    rng = np.random.default_rng(seed)
    dense, faces = trimesh.sample.sample_surface(mesh, 40000, seed=seed)
    normals = mesh.face_normals[faces]
    for _ in range(count):
        near = np.flatnonzero(np.linalg.norm(dense - dense[rng.integers(len(dense))], axis=1)
                              < 0.04)
        pick = rng.choice(near, 200)
        yield dense[pick], normals[pick]


# a shorter recipe than the shipped one (cold fits stop at 1000 iterations, warm at 100): what
# is tested is which starts run and which wins, not how far each goes; a shipped cold restart
# takes up to a minute on a CPU without bf16 units
SHORT_FIT = {"max_iterations": 200, "max_iterations_warm": 60}


def _config(**changes) -> ReconConfig:
    return dataclasses.replace(ReconConfig.from_yaml(), fit_overrides=SHORT_FIT, **changes)


def test_a_doubled_touch_count_brings_a_cold_fit_and_the_lower_loss_wins() -> None:
    base = _config()
    recon = Reconstructor(dataclasses.replace(base, cold_restarts=True))
    recon.set_object(np.eye(4), 1.0)  # the normalised frame is the world here
    stuck = torch.full_like(recon.mean_latent, 0.5)  # far from any shape the touches show
    losses = {}
    for i, (points, normals) in enumerate(_patches("bottle:1001", 4)):
        recon.add_patch(i, points, normals)
        if i == 0:
            recon.fit()
            assert recon.cold_at == 1
            recon.latent = stuck.clone()  # as if the warm chain had wandered off
            continue
        fit = recon.fit()
        losses[i + 1] = fit.result.loss
    assert recon.cold_at == 4, "cold fits at 1, 2 and 4 touches"
    plain = Reconstructor(base)
    plain.set_object(np.eye(4), 1.0)
    for i, (points, normals) in enumerate(_patches("bottle:1001", 4)):
        plain.add_patch(i, points, normals)
    plain.fit()
    plain.latent = stuck.clone()
    plain.fit()  # warm from the stuck code, no restart
    assert losses[4] < 0.8 * plain.last_fit.result.loss, (
        f"with restarts {losses[4]:.5f}, stuck warm chain {plain.last_fit.result.loss:.5f}")


def test_a_staged_fit_reaches_the_one_batch_fit() -> None:
    """fit_first (published at once by a live graph) then fit_pending (the restarts that are
    due) end where fit() does with all starts in one batch. Not bit for bit: a batch of another
    size rounds otherwise, which 100+ iterations carry along, so: the same loss within 2 %, the
    same code within 5 % of its norm. In float32 on every CPU: in bf16 (an AMD EPYC with
    AVX512-BF16) the 1-touch fits ended 7 % apart, in two minima of a fit one patch leaves
    open, where an AVX2 CPU running float32 stayed within 2 %."""
    exact = dataclasses.replace(ReconConfig.from_yaml(),
                                fit_overrides={**SHORT_FIT, "bf16": False})
    one, staged = Reconstructor(exact), Reconstructor(exact)
    for recon in (one, staged):
        recon.set_object(np.eye(4), 1.0)
    for i, (points, normals) in enumerate(_patches("mug:1003", 4)):
        for recon in (one, staged):
            recon.add_patch(i, points, normals)
        if i not in (0, 1, 3):  # fits at 1, 2 and 4 touches: every one a cold start
            continue
        # each fit from the same state (a chain of fits would carry float differences along)
        staged.latent = None if one.latent is None else one.latent.clone()
        staged.cold_at = one.cold_at
        batched = one.fit()
        first = staged.fit_first()
        assert staged.restarts_pending(), f"{i + 1} touches: the cold starts are left for later"
        later = staged.fit_pending()
        assert not staged.restarts_pending()
        final = later or first
        assert final.result.loss <= first.result.loss
        assert np.isclose(final.result.loss, batched.result.loss, rtol=0.02), (
            f"{i + 1} touches: staged loss {final.result.loss:.6g}, one batch "
            f"{batched.result.loss:.6g}")
        apart = float((staged.latent - one.latent).norm() / one.latent.norm())
        assert apart < 0.05, f"{i + 1} touches: the codes are {apart:.1%} apart"
    staged.add_patch(99, *next(_patches("mug:1003", 1, seed=5)))
    staged.fit_first()  # 5 touches, last cold start at 4: no restart due
    assert not staged.restarts_pending() and staged.fit_pending() is None


def test_code_defaults_equal_the_shipped_recon_yaml() -> None:
    """A recon YAML that names only what it changes (config/ablations/) means the shipped
    settings plus that change only if the code's defaults are the shipped ones."""
    code, shipped = ReconConfig(), ReconConfig.from_yaml()
    differ = [f.name for f in dataclasses.fields(code)
              if getattr(code, f.name) != getattr(shipped, f.name)]
    assert not differ, f"ReconConfig defaults differ from config/recon.yaml in {differ}"


def test_every_recon_ablation_file_loads() -> None:
    """The regenerate script's --recon-config files (config/ablations/recon_*.yaml) load with
    their keys known and values in range: a mistyped key fails here, not hours into a run."""
    ablations = Path(__file__).resolve().parents[1] / "src/touchsdf_recon/config/ablations"
    paths = sorted(ablations.glob("recon_*.yaml"))
    assert paths, f"no recon ablation files under {ablations}"
    for path in paths:
        ReconConfig.from_yaml(path)  # raises ValueError naming the file and the key


def test_a_partial_recon_yaml_is_the_shipped_settings_plus_its_change(tmp_path) -> None:
    """Sections a partial file leaves out (or names in part) keep the shipped values, not the
    section dataclass's own defaults (the live meshing is 128^3 in recon.yaml, 256^3 in
    MeshingConfig)."""
    partial = tmp_path / "partial.yaml"
    partial.write_text("cold_restarts: true\nlive_meshing: {bf16: false}\n")
    got, shipped = ReconConfig.from_yaml(partial), ReconConfig.from_yaml()
    want = dataclasses.replace(shipped, cold_restarts=True, live_meshing=dataclasses.replace(
        shipped.live_meshing, bf16=False))
    differ = [f.name for f in dataclasses.fields(got) if getattr(got, f.name) != getattr(want,
                                                                                     f.name)]
    assert not differ, f"a partial recon YAML changed {differ} beyond what it names"
