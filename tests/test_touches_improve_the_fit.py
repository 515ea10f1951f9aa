"""With the shipped models, more touches give a better reconstruction of unseen objects:
CD(5) > CD(10) > CD(20) in expectation over objects and seeds (TouchSDF's central claim), here
over cameras, mugs and bottles, and 20 touches beat 5 within each of those categories.

Single runs need not improve at every step (a touch can land where the shape was already right
and pull the fit elsewhere), so the claim is checked on means.
"""

from __future__ import annotations

import numpy as np
import pytest

# 827 s on a 2-core CPU without bf16 units (each checkpoint's fit is a cold restart from 4
# starts), a few minutes on one with them: its own timeout. One run per category is not enough
# (camera:1000 seed 0 alone: CD 0.00101 / 0.00137 / 0.00104 at 5 / 10 / 20 touches).
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]

TOUCHES = (5, 10, 20)
# unseen instances (>= 1000 are never trained on): two objects and two seeds per category
RUNS = {"camera": [("camera:1000", 0), ("camera:1002", 1)],
        "mug": [("mug:1000", 0), ("mug:1002", 1)],
        "bottle": [("bottle:1001", 1), ("bottle:1002", 0)]}


def test_cd_falls_as_touches_grow_on_unseen_objects_of_three_categories():
    from touchsdf_bringup.reconstruct_object import run

    curves: dict[str, list[list[float]]] = {}
    for category, runs in RUNS.items():
        for spec, seed in runs:
            result = run(spec, max(TOUCHES), seed, mode="cnn", checkpoints=TOUCHES,
                         final_resolution=128, progress=False)
            assert result.metrics["category"] == category, f"{spec} is a {result.metrics['category']}"
            cds = {c["touches"]: c["chamfer_distance"] for c in result.curve}
            assert set(cds) == set(TOUCHES), f"{spec} seed {seed}: touches missing {cds}"
            assert all(np.isfinite(list(cds.values()))), f"{spec} seed {seed}: CD {cds}"
            curves.setdefault(category, []).append([cds[n] for n in TOUCHES])
    report = {c: np.round(v, 5).tolist() for c, v in curves.items()}
    for category, runs in curves.items():
        first, *_, last = np.mean(runs, axis=0)
        assert last < first, (
            f"{category}: mean CD at {TOUCHES[-1]} touches {last:.5f} must beat {TOUCHES[0]} "
            f"touches {first:.5f}; runs {report[category]}")
    mean = np.mean([curve for runs in curves.values() for curve in runs], axis=0)
    assert mean[0] > mean[1] > mean[2], (
        f"mean CD at {'/'.join(map(str, TOUCHES))} touches {mean.round(5).tolist()} must fall; "
        f"runs by category {report}")
