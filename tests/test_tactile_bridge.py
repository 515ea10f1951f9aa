"""The driver bridge's core (no rclpy): encodings, crop/resize, pose matching, contact episodes,
the preprocessing hook, and perception + recon importable without the simulator package."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from touchsdf_common.image_noise import add_pixel_noise
from touchsdf_perception.tactile_bridge import (
    BridgeConfig,
    ContactEpisodes,
    Frame,
    PoseBuffer,
    contact_area_px,
    fit_to_model,
    image_to_penetration,
    load_preprocess,
    run_preprocess,
    stamp_seconds,
)

CONFIG = BridgeConfig()


def press(size: int = 256, depth_m: float = 0.001, radius_px: float = 40.0) -> np.ndarray:
    """A round press in the middle of a size x size map: a spherical cap, metres."""
    y, x = np.mgrid[:size, :size] - (size - 1) / 2
    r2 = (x**2 + y**2) / radius_px**2
    return np.where(r2 < 1, depth_m * (1 - r2), 0).astype(np.float32)


# ------------------------------------------------------------------------------ encodings
def test_each_encoding_reads_as_penetration_metres():
    depth = press()
    np.testing.assert_array_equal(image_to_penetration(depth, "32FC1", CONFIG), depth)
    mm = np.round(depth * 1e4).astype(np.uint16)  # 0.1 mm counts
    got = image_to_penetration(mm, "16UC1", BridgeConfig(depth_scale_16uc1_m=1e-4))
    np.testing.assert_allclose(got, mm * 1e-4, rtol=1e-6)
    intensity = np.round(255 * depth / 0.005).astype(np.uint8)
    got = image_to_penetration(intensity, "mono8", CONFIG)
    np.testing.assert_allclose(got, depth, atol=0.005 / 255)
    rgb = np.repeat(intensity[..., None] + 10, 3, axis=2)  # a skin at rest reads 10
    got = image_to_penetration(rgb, "rgb8", BridgeConfig(intensity_offset=10))
    np.testing.assert_allclose(got, depth, atol=0.005 / 255)


def test_nan_and_negative_depths_read_as_no_penetration():
    depth = press()
    depth[0, :10] = np.nan
    depth[1, :10] = -0.002
    got = image_to_penetration(depth, "32FC1", CONFIG)
    assert np.isfinite(got).all() and got.min() == 0 and got[:2, :10].max() == 0


@pytest.mark.parametrize("data,encoding,needle", [
    (np.zeros((4, 4), np.float32), "yuv422", "unknown encoding"),
    (np.zeros((4, 4, 3), np.uint8), "mono8", r"must be \(H, W\)"),
    (np.zeros((4, 4), np.uint8), "rgb8", r"must be \(H, W, 3\)"),
    (np.zeros((1, 4), np.float32), "32FC1", "too small"),
    (np.full((4, 4), 0.5, np.float32), "32FC1", "exceeds"),
])
def test_bad_images_are_refused_with_the_reason(data, encoding, needle):
    with pytest.raises(ValueError, match=needle):
        image_to_penetration(data, encoding, CONFIG)


# ------------------------------------------------------------------------------ crop / resize
def test_a_model_size_map_passes_unchanged_and_others_are_fitted():
    depth = press()
    np.testing.assert_array_equal(fit_to_model(depth, CONFIG), depth)
    wide = np.zeros((256, 320), np.float32)
    wide[:, 32:288] = depth  # a 320x240-style sensor: the disc in the centred square
    np.testing.assert_array_equal(fit_to_model(wide, CONFIG), depth)
    big = np.kron(depth, np.ones((2, 2), np.float32))  # 512x512: block means
    np.testing.assert_allclose(fit_to_model(big, CONFIG), depth, atol=1e-7)
    odd = fit_to_model(press(size=300, radius_px=40 * 300 / 256), CONFIG)
    assert odd.shape == (256, 256)
    assert abs(int((odd > 0).sum()) - int((depth > 0).sum())) < 0.05 * (depth > 0).sum()
    boxed = fit_to_model(wide, BridgeConfig(crop_px=(32, 0, 256, 256)))
    np.testing.assert_array_equal(boxed, depth)
    with pytest.raises(ValueError, match="does not fit"):
        fit_to_model(wide, BridgeConfig(crop_px=(100, 0, 256, 256)))
    with pytest.raises(ValueError, match="crop_px"):
        BridgeConfig(crop_px=(0, 0, 10))


# ------------------------------------------------------------------------------ contact
@pytest.mark.parametrize("std_m,recall", [(0.0, 0.95), (1e-4, 0.8), (3e-4, 0.5)])
def test_contact_is_found_in_noise_and_not_without_a_press(std_m, recall):
    """The rim shallower than the noise threshold is lost: a 1 mm cap under 0.3 mm of noise
    keeps about 58 % of its area, plenty to decide contact."""
    rng = np.random.default_rng(0)
    area = contact_area_px(add_pixel_noise(press(), std_m, rng), CONFIG)
    true = int((press() > 0).sum())
    assert area >= recall * true, f"noise {std_m}: contact {area} px of {true}"
    blank = contact_area_px(add_pixel_noise(np.zeros((256, 256), np.float32), std_m, rng), CONFIG)
    assert blank < CONFIG.contact_min_area_px, f"noise {std_m} alone reads as {blank} px contact"


# ------------------------------------------------------------------------------ poses
def test_poses_match_by_stamp_within_the_tolerance():
    buffer = PoseBuffer(history_s=1.0)
    for k in range(10):
        pose = np.eye(4)
        pose[0, 3] = k
        buffer.add(10.0 + 0.01 * k, pose, "world")
    pose, frame = buffer.lookup(10.052, tolerance_s=0.004)
    assert pose[0, 3] == 5 and frame == "world"
    assert buffer.lookup(10.3, tolerance_s=0.02) is None, "a stale pose must not match"
    with pytest.raises(ValueError, match="older than"):
        buffer.add(9.0, np.eye(4), "world")
    buffer.add(12.0, np.eye(4), "world")
    assert buffer.lookup(10.05, tolerance_s=0.1) is None, "history beyond 1 s is dropped"


# ------------------------------------------------------------------------------ episodes
def frame(stamp_s: float, area: int, x_m: float = 0.0) -> Frame:
    pose = np.eye(4)
    pose[0, 3] = x_m
    return Frame(stamp_s, None, np.zeros((2, 2), np.float32), pose, "world", area)


def test_peak_emits_the_largest_contact_of_each_episode_when_it_ends():
    episodes = ContactEpisodes("peak", timeout_s=0.5)
    assert episodes.push(frame(0.00, 100), True) is None
    assert episodes.push(frame(0.03, 300), True) is None
    assert episodes.push(frame(0.06, 200), True) is None
    out = episodes.push(frame(0.09, 0), False)
    assert out is not None and out.contact_area_px == 300 and out.stamp_s == 0.03
    assert episodes.push(frame(0.12, 0), False) is None, "no episode, no touch"
    episodes.push(frame(0.15, 150), True)
    out = episodes.push(frame(1.0, 400), True)  # a gap of 0.85 s ends the first episode
    assert out is not None and out.contact_area_px == 150
    assert episodes.take().contact_area_px == 400 and episodes.take() is None


def test_a_contact_elsewhere_ends_the_episode_when_the_release_frame_was_lost():
    """The simulator's driver stream: three pressed frames, one released, 0.35 s to the next
    touch (less than the timeout). Without the released frame (lost best effort, or dropped
    for want of its pose), the next touch's contact 50 mm away must still be a touch of its own."""
    episodes = ContactEpisodes("peak", timeout_s=0.5, max_travel_m=0.01)
    for k, stamp in enumerate((0.00, 0.04, 0.08)):
        assert episodes.push(frame(stamp, 300 + k, x_m=0.002 * k), True) is None, (
            "frames 2 mm apart (pressing along the normal) belong to one touch")
    out = episodes.push(frame(0.43, 500, x_m=0.05), True)
    assert out is not None and out.contact_area_px == 302, "the first touch must be emitted"
    assert episodes.push(frame(0.47, 400, x_m=0.051), True) is None
    assert episodes.take().contact_area_px == 500, "the second touch keeps its own peak"
    unbounded = ContactEpisodes("peak", timeout_s=0.5)
    unbounded.push(frame(0.0, 300), True)
    assert unbounded.push(frame(0.43, 500, x_m=0.05), True) is None, "default: no travel rule"
    with pytest.raises(ValueError, match="max_travel_m"):
        ContactEpisodes("peak", 0.5, max_travel_m=0.0)


def test_the_recorded_driver_stream_gives_twenty_touches_without_its_release_frames():
    """bags/mug_1003_driver_20touches through the core (pose matching, conversion, episodes):
    20 touches as recorded, and still 20 when every frame without contact is taken out."""
    from pathlib import Path

    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image
    from touchsdf_bringup.bags import read_bag
    from touchsdf_msgs_py import image_to_array, pose_to_matrix

    bag = Path(__file__).resolve().parents[1] / "bags" / "mug_1003_driver_20touches"
    poses, images = PoseBuffer(history_s=1e9), []
    for m in read_bag(bag, ["/touchsdf/tactile/raw", "/touchsdf/tactile/pose"]):
        if m.topic.endswith("pose"):
            msg = deserialize_message(m.raw, PoseStamped)
            poses.add(stamp_seconds(msg.header.stamp), pose_to_matrix(msg.pose),
                      msg.header.frame_id)
        else:
            images.append(deserialize_message(m.raw, Image))
    frames = []
    for msg in images:
        stamp = stamp_seconds(msg.header.stamp)
        pose, frame_id = poses.lookup(stamp, CONFIG.pose_tolerance_s)
        penetration = fit_to_model(image_to_penetration(
            image_to_array(msg, require_finite=False), msg.encoding, CONFIG), CONFIG)
        area = contact_area_px(penetration, CONFIG)
        frames.append((Frame(stamp, None, penetration, pose, frame_id, area),
                       area >= CONFIG.contact_min_area_px))

    def touches(stream) -> int:
        episodes = ContactEpisodes("peak", CONFIG.episode_timeout_s, CONFIG.episode_max_travel_m)
        out = [episodes.push(f, contact) for f, contact in stream] + [episodes.take()]
        return sum(t is not None for t in out)

    assert len(frames) == 80 and sum(c for _, c in frames) == 60, "the bag: 20 x (3 + 1) frames"
    assert touches(frames) == 20
    assert touches([(f, c) for f, c in frames if c]) == 20, (
        "without the release frames, touches 0.35 s apart merged (the travel rule is off?)")


def test_every_emits_each_contact_frame():
    episodes = ContactEpisodes("every", timeout_s=0.5)
    assert episodes.push(frame(0.0, 100), True).contact_area_px == 100
    assert episodes.push(frame(0.1, 0), False) is None
    with pytest.raises(ValueError, match="emit"):
        ContactEpisodes("sometimes", 0.5)


# ------------------------------------------------------------------------------ preprocess hook
def test_the_preprocess_hook_loads_a_function_and_checks_what_it_returns():
    identity = load_preprocess("")
    depth = press()
    assert identity(depth) is depth
    root = load_preprocess("numpy:sqrt")  # any module:function taking and returning a map
    np.testing.assert_allclose(run_preprocess(root, depth), np.sqrt(depth))
    for spec, needle in [("numpy", "module:function"), ("no_such_module:f", "cannot load"),
                         ("numpy:pi", "not callable")]:
        with pytest.raises(ValueError, match=needle):
            load_preprocess(spec)
    with pytest.raises(ValueError, match="shape"):
        run_preprocess(lambda m: m[:10], depth)
    with pytest.raises(ValueError, match="negative"):
        run_preprocess(lambda m: -m - 1, depth)


# ------------------------------------------------------------------------------ packaging
def test_perception_and_recon_import_without_the_simulator():
    """Every perception and recon module (nodes and cores) imports with touchsdf_sim made
    unimportable: a robot without PyBullet needs neither the simulator nor its package."""
    script = textwrap.dedent("""
        import importlib, pkgutil, sys
        sys.modules["touchsdf_sim"] = None  # any import of it raises ImportError
        import touchsdf_perception, touchsdf_recon
        names = []
        for package in (touchsdf_perception, touchsdf_recon):
            for info in pkgutil.iter_modules(package.__path__, package.__name__ + "."):
                importlib.import_module(info.name)
                names.append(info.name)
        assert "touchsdf_perception.tactile_bridge_node" in names
        assert "touchsdf_recon.recon_node" in names
        assert "pybullet" not in sys.modules, "perception or recon pulled in PyBullet"
        print(len(names))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, f"an import needs touchsdf_sim:\n{done.stderr[-3000:]}"
    assert int(done.stdout.strip().splitlines()[-1]) >= 20


def test_package_manifests_do_not_depend_on_the_simulator():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "src"
    for package in ("touchsdf_perception", "touchsdf_recon", "touchsdf_common",
                    "touchsdf_objects"):
        text = (root / package / "package.xml").read_text()
        assert "<exec_depend>touchsdf_sim</exec_depend>" not in text, f"{package} needs the sim"
