"""Training the touch chart CNN on synthetic touches: loss goes down, tilt is learned,
runs are seed-deterministic and resumable, the CLI fails cleanly."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree
from touchsdf_perception.cnn_config import CNNRunConfig, TouchCNNConfig, TrainConfig
from touchsdf_perception.predictor import PatchPredictor
from touchsdf_perception.sensor import SensorGrid
from touchsdf_perception.synthetic_touches import SyntheticTouchDataset, SyntheticTouchSpec
from touchsdf_perception.touch_cnn import TouchCNN, load_touch_cnn
from touchsdf_perception.train_touch_cnn import (
    chamfer_batch,
    dihedral_augment,
    evaluate,
    load_split,
    main,
    train_touch_cnn,
)

# 64 px images and four stride-2 convs (64 -> 4, flatten 512) keep tests ~16x cheaper than 256
SPEC = SyntheticTouchSpec(image_size_px=64, kinds=("plane",))
MODEL = TouchCNNConfig(image_size_px=64, strides=(2, 2, 1, 2, 2, 1, 1, 1, 1))
TRAIN = TrainConfig(epochs=3, lr=1e-3, lr_patience=1000, chart_samples=300, gt_points=300,
                    seed=0, num_threads=1)


def _cfg(**train) -> CNNRunConfig:
    return CNNRunConfig(MODEL, dataclasses.replace(TRAIN, **train), "test")


def test_chamfer_batch_is_the_squared_chamfer() -> None:
    a = torch.tensor([[[0.0, 0, 0], [1, 0, 0]]], dtype=torch.float64) * 1e-3 + 0.02
    b = torch.tensor([[[0.0, 0, 0]]], dtype=torch.float64) * 1e-3 + 0.02
    # a->b: (0 + 1e-6)/2 ; b->a: 0
    assert torch.allclose(chamfer_batch(a, b), torch.tensor([0.5e-6], dtype=torch.float64))


def test_dihedral_augmentation_keeps_image_and_patch_consistent() -> None:
    spec = dataclasses.replace(SPEC, kinds=("sphere",))
    data = SyntheticTouchDataset(8, 4, spec)
    items = [data[i] for i in range(8)]
    images = torch.stack([torch.from_numpy(it["image"]) for it in items])
    m = min(len(it["patch_points"]) for it in items)
    points = torch.stack([torch.from_numpy(it["patch_points"][:m]) for it in items])
    aug_images, aug_points = dihedral_augment(images, points, torch.Generator().manual_seed(0))
    grid = SensorGrid.make(0.02, 64)
    changed = 0
    for k in range(8):
        pts, _ = grid.surface_points(aug_images[k].double().numpy())
        full = np.asarray(items[k]["patch_points"][:m], np.float64)
        changed += not np.allclose(aug_points[k].numpy(), full)
        # every augmented GT point is an augmented-image contact pixel
        gap, _ = cKDTree(pts).query(aug_points[k].double().numpy())
        assert gap.max() < 1e-6, f"touch {k}: augmented patch off the image by {gap.max():.2e} m"
    assert changed >= 4, f"only {changed} of 8 touches were transformed"


def test_tiny_training_run_lowers_the_loss(tmp_path) -> None:
    train = SyntheticTouchDataset(128, 0, SPEC)  # 8 steps per epoch, 3 epochs = 24 steps
    val = SyntheticTouchDataset(32, 1000, SPEC)
    torch.manual_seed(TRAIN.seed)
    initial = evaluate(TouchCNN(MODEL), load_split(val, 300, 64, TRAIN.seed + 1), 300, 64,
                       TRAIN.seed)["cd_mm2"]
    card = train_touch_cnn(_cfg(), train, val, tmp_path, progress=False)
    hist = card["history"]
    assert hist[-1]["train_loss"] < 0.5 * hist[0]["train_loss"], f"train loss {hist}"
    final = card["metrics"]["val"]["cd_mm2"]
    assert final < 0.8 * initial, f"val CD {initial:.3g} -> {final:.3g} mm^2 did not drop"
    assert card["data"]["objects"]["val"][0].startswith("plane:")
    model, card2 = load_touch_cnn(tmp_path, MODEL)
    assert card2["metrics"]["val"]["cd_mm2"] == pytest.approx(final)


def test_resume_continues_the_same_run(tmp_path) -> None:
    train = SyntheticTouchDataset(48, 0, SPEC)
    val = SyntheticTouchDataset(16, 1000, SPEC)
    straight = train_touch_cnn(_cfg(epochs=2), train, val, tmp_path / "a", progress=False)
    train_touch_cnn(_cfg(epochs=1), train, val, tmp_path / "b", progress=False)
    # same run, now allowed 2 epochs: the checkpoint's config must match, so patch it in place
    ckpt_path = tmp_path / "b" / "checkpoint.pt"
    ckpt = torch.load(ckpt_path, weights_only=True)
    conf = json.loads(ckpt["config_json"])
    conf["train"]["epochs"] = 2
    ckpt["config_json"] = json.dumps(conf)
    torch.save(ckpt, ckpt_path)
    resumed = train_touch_cnn(_cfg(epochs=2), train, val, tmp_path / "b", resume=True,
                              progress=False)
    a = [h["train_loss"] for h in straight["history"]]
    b = [h["train_loss"] for h in resumed["history"]]
    assert a == b, f"resumed run differs: {a} vs {b}"
    wa = torch.load(tmp_path / "a" / "touch_cnn.pt", weights_only=True)
    wb = torch.load(tmp_path / "b" / "touch_cnn.pt", weights_only=True)
    assert all(torch.equal(wa[k], wb[k]) for k in wa), "resumed weights differ"
    with pytest.raises(ValueError, match="exists"):
        train_touch_cnn(_cfg(epochs=2), train, val, tmp_path / "b", progress=False)
    with pytest.raises(ValueError, match="another config"):
        train_touch_cnn(_cfg(epochs=2, lr=5e-4), train, val, tmp_path / "b", resume=True,
                        progress=False)


def test_cnn_learns_plane_tilt(tmp_path) -> None:
    """Tolerance: on unseen planes tilted 0..34 deg, the plane fitted to the 25 predicted
    vertices is within 4 deg mean / 10 deg max of the true tilt, flat to 0.8 mm rms, and passes
    within 0.25 mm of the true contact patch's centroid on average, 0.75 mm at worst (after
    ~15 s of training). The worst of the 40 is the float kernels' as much as the CNN's: 0.52 mm
    (mean 0.17 mm) on an AMD EPYC with AVX-512, where the CPUs before stayed under 0.5 mm."""
    train = SyntheticTouchDataset(256, 0, SPEC)
    val = SyntheticTouchDataset(32, 1000, SPEC)
    train_touch_cnn(_cfg(epochs=25), train, val, tmp_path, progress=False)
    pred = PatchPredictor("cnn", model_dir=tmp_path)
    test = SyntheticTouchDataset(40, 5000, SPEC)  # unseen tilts / depths
    items = [test[i] for i in range(len(test))]
    charts = pred.predict_charts(np.stack([it["image"] for it in items]))
    errors, rms, shift = [], [], []
    for verts, it in zip(charts, items, strict=True):
        centred = verts - verts.mean(axis=0)
        _, s, vt = np.linalg.svd(centred)
        normal = vt[2] if vt[2, 2] < 0 else -vt[2]
        errors.append(np.degrees(np.arccos(np.clip(normal @ it["normal_sensor"], -1, 1))))
        rms.append(s[2] / np.sqrt(len(verts)))
        shift.append(abs((it["patch_points"].mean(0) - verts.mean(0)) @ normal))
    errors = np.array(errors)
    msg = f"tilt error mean {errors.mean():.2f} max {errors.max():.2f} deg"
    assert errors.mean() < 4.0 and errors.max() < 10.0, msg
    assert max(rms) < 8e-4, f"predicted charts not flat: rms up to {max(rms) * 1e3:.2f} mm"
    shift = np.array(shift)
    assert shift.mean() < 2.5e-4 and shift.max() < 7.5e-4, (
        f"chart plane misses the contact by {shift.mean() * 1e3:.2f} mm on average, "
        f"{shift.max() * 1e3:.2f} mm at worst")


def test_cli_fails_cleanly(tmp_path, capsys) -> None:
    assert main(["--data", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) != 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("train_touch_cnn: error:") and "\n" not in err, err
    assert main(["--config", str(tmp_path / "x.yaml"), "--data", ".", "--out", "o"]) != 0
    assert "config file not found" in capsys.readouterr().err


def test_noise_augmentation_is_reproducible_segmented_and_leaves_the_rest(tmp_path) -> None:
    """Noisy copies of a fraction of the batch, cut to their contact as perception does; the
    same seed gives the same batch; the whole run stays seed-deterministic."""
    from touchsdf_perception.train_touch_cnn import noise_augment

    data = SyntheticTouchDataset(16, 0, SPEC)
    images = torch.stack([torch.from_numpy(np.asarray(data[i]["image"], np.float32))
                          for i in range(16)])
    tc = dataclasses.replace(TRAIN, augment_noise_fraction=0.5, augment_noise_max_m=2e-4,
                             augment_blur_max_px=1.0)
    a, b = noise_augment(images, tc, 7), noise_augment(images, tc, 7)
    assert torch.equal(a, b), "the same seed must give the same augmented batch"
    changed = [k for k in range(16) if not torch.equal(a[k], images[k])]
    assert 3 <= len(changed) <= 13, f"about half the batch should change, got {changed}"
    from scipy.ndimage import binary_dilation

    for k in changed:  # blur widens the contact a little; noise further out must be gone
        far = torch.from_numpy(~binary_dilation(images[k].numpy() > 0, iterations=4))
        assert (a[k][far] > 0).float().mean() < 0.001, "noise away from the contact stayed"
    assert torch.equal(noise_augment(images, TRAIN, 7), images), "fraction 0: no change"
    with pytest.raises(ValueError, match="augment_noise_fraction"):
        TrainConfig(augment_noise_fraction=1.5)
    cfg = _cfg(epochs=1, augment_noise_fraction=0.5, augment_noise_max_m=2e-4)
    train, val = SyntheticTouchDataset(32, 0, SPEC), SyntheticTouchDataset(8, 1000, SPEC)
    one = train_touch_cnn(cfg, train, val, tmp_path / "a", progress=False)
    two = train_touch_cnn(cfg, train, val, tmp_path / "b", progress=False)
    assert one["history"][0]["train_loss"] == two["history"][0]["train_loss"]
    assert one["config"]["train"]["augment_noise_fraction"] == 0.5, "the card records it"


def test_init_from_starts_from_the_given_model(tmp_path) -> None:
    train, val = SyntheticTouchDataset(32, 0, SPEC), SyntheticTouchDataset(8, 1000, SPEC)
    train_touch_cnn(_cfg(epochs=1), train, val, tmp_path / "start", progress=False)
    frozen = _cfg(epochs=1, lr=0.0, init_from=str(tmp_path / "start"))
    train_touch_cnn(frozen, train, val, tmp_path / "tuned", progress=False)
    start = torch.load(tmp_path / "start" / "touch_cnn.pt", weights_only=True)
    tuned = torch.load(tmp_path / "tuned" / "touch_cnn.pt", weights_only=True)
    learned = [k for k in start if "running_" not in k and "num_batches" not in k]  # not BN stats
    assert all(torch.equal(start[k], tuned[k]) for k in learned), "lr 0: the start, unchanged"
    with pytest.raises(ValueError):
        train_touch_cnn(_cfg(epochs=1, init_from=str(tmp_path / "missing")), train, val,
                        tmp_path / "bad", progress=False)
