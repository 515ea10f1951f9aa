"""With the shipped models, more touches give a better reconstruction of an unseen object:
CD(5) > CD(10) > CD(20) in expectation over objects and seeds (TouchSDF's central claim)."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def test_cd_falls_as_touches_grow_on_unseen_cameras():
    from touchsdf_bringup.reconstruct_object import run

    curves = []
    for spec in ("camera:1000", "camera:1002"):
        for seed in (0, 1):
            result = run(spec, 20, seed, mode="cnn", checkpoints=(5, 10, 20),
                         final_resolution=128, progress=False)
            cds = {c["touches"]: c["chamfer_distance"] for c in result.curve}
            assert set(cds) == {5, 10, 20}, f"{spec} seed {seed}: touches missing {cds}"
            curves.append([cds[5], cds[10], cds[20]])
    mean = np.mean(curves, axis=0)
    assert mean[0] > mean[1] > mean[2], (
        f"mean CD at 5/10/20 touches {mean.round(5).tolist()} must fall; runs {curves}")
