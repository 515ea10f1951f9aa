"""SessionStore: a recon session survives a restart, and only the very same session comes back."""

from __future__ import annotations

import numpy as np
from touchsdf_recon.reconstructor import Patch
from touchsdf_recon.session_store import SessionKey, SessionStore


def _patch(touch_id: int, n: int = 7) -> Patch:
    rng = np.random.default_rng(touch_id)
    normals = rng.normal(size=(n, 3))
    return Patch(touch_id, rng.uniform(-0.5, 0.5, (n, 3)),
                 normals / np.linalg.norm(normals, axis=1, keepdims=True), np.zeros(n))


KEY = SessionKey.of("mug:1003", np.eye(4), 0.2, 123456789)


def test_a_reopened_session_returns_every_patch_unchanged(tmp_path):
    store = SessionStore(tmp_path / "s")
    assert store.open(KEY) == ([], [])
    for i in (3, 0, 11):
        store.append(_patch(i))
    patches, problems = SessionStore(tmp_path / "s").open(KEY)  # a new process
    assert problems == []
    assert [p.touch_id for p in patches] == [0, 3, 11]
    for got in patches:
        want = _patch(got.touch_id)
        np.testing.assert_array_equal(got.points, want.points)
        np.testing.assert_array_equal(got.normals, want.normals)
        np.testing.assert_array_equal(got.sdf, want.sdf)


def test_a_patchs_sensor_free_space_comes_back_and_an_older_file_has_none(tmp_path):
    store = SessionStore(tmp_path / "s")
    store.open(KEY)
    rng = np.random.default_rng(5)
    with_free = _patch(1)
    with_free.free_points, with_free.free_bounds = rng.normal(size=(4, 3)), rng.uniform(0, 1, 4)
    store.append(with_free)
    # a file written before free space was kept: the three arrays and the id only
    np.savez(store.patch_dir / "00000002.npz", touch_id=np.int64(2), points=_patch(2).points,
             normals=_patch(2).normals, sdf=_patch(2).sdf)
    patches, problems = SessionStore(tmp_path / "s").open(KEY)
    assert problems == []
    got = {p.touch_id: p for p in patches}
    np.testing.assert_array_equal(got[1].free_points, with_free.free_points)
    np.testing.assert_array_equal(got[1].free_bounds, with_free.free_bounds)
    assert got[2].free_points.shape == (0, 3) and got[2].free_bounds.shape == (0,)


def test_another_session_of_the_same_object_starts_empty(tmp_path):
    store = SessionStore(tmp_path)
    store.open(KEY)
    store.append(_patch(0))
    later_run = SessionKey.of("mug:1003", np.eye(4), 0.2, 999)  # the sim restarted: new stamp
    assert store.open(later_run) == ([], []), "a new run must not inherit the old run's touches"
    assert store.open(KEY) == ([], []), "the discarded session must be gone"
    moved = np.eye(4)
    moved[0, 3] = 0.01
    store.open(KEY)
    store.append(_patch(1))
    assert store.open(SessionKey.of("mug:1003", moved, 0.2, 123456789)) == ([], [])


def test_clear_reports_and_deletes_what_it_held(tmp_path):
    store = SessionStore(tmp_path)
    store.open(KEY)
    for i in range(4):
        store.append(_patch(i))
    assert store.clear() == 4
    assert store.open(KEY) == ([], [])


def test_a_damaged_patch_file_is_reported_and_the_rest_recovered(tmp_path):
    store = SessionStore(tmp_path)
    store.open(KEY)
    for i in range(3):
        store.append(_patch(i))
    (store.patch_dir / "00000001.npz").write_bytes(b"PK\x03\x04 truncated")
    patches, problems = SessionStore(tmp_path).open(KEY)
    assert [p.touch_id for p in patches] == [0, 2]
    assert len(problems) == 1 and "00000001.npz" in problems[0], problems


def test_a_garbage_key_file_means_no_stored_session(tmp_path):
    store = SessionStore(tmp_path)
    store.open(KEY)
    store.append(_patch(0))
    (tmp_path / "session.json").write_text("{not json")
    assert store.stored_key() is None
    assert store.open(KEY) == ([], [])
