"""Hypothesis fuzz of the node callbacks, in process (issue #8: validation at every entry).

Each node is built once per module on a reserved ROS_DOMAIN_ID with LOCALHOST discovery and is
never spun: the tests call the subscription and service callbacks directly with generated
messages. A generated message is a known-good one with none, one or two parts broken (image
size, encoding, step, data length, NaN/inf pixels, point-cloud fields, point_step, row_step,
counts, NaN points, frame ids, duplicate ids, non-unit quaternions, scales, poses, object specs,
mesh files that are missing or garbage), so every check is reached with the rest of the message
good. Touch ids are assigned in the test (fresh, a duplicate, or any uint32) so a failing example
replays the same way.

Property, for every message: no exception escapes the callback, and the message is either
accepted (queued / stored / response success) or counted under exactly one named cause in
node.health. What was accepted must be usable (checked independently of the node), and after the
fuzzing a known-good message is still accepted and processed. Run with
--hypothesis-show-statistics to see how often each cause was hit.
"""

from __future__ import annotations

import array
import itertools
import math
import os
import re
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import touchsdf_msgs_py as tm
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import Image, PointCloud2, PointField

from touchsdf_msgs.msg import LocalSurface, ObjectInfo, TactileContact
from touchsdf_msgs.srv import LoadObject, SuggestTouch, Touch

NAN, INF = math.nan, math.inf
CAUSE = re.compile(r"^[a-z][a-z0-9_]*$")
FUZZ = dict(deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
IMAGE_SIZE = 256
OBJECT_ID = "fuzz:object"
OBJECT_XYZ = (0.4, 0.0, 0.1)
OBJECT_SCALE = 0.2
SENSOR_XYZ = (0.4, 0.0, 0.2)
DOWN = (1.0, 0.0, 0.0, 0.0)  # sensor +z pointing down (half turn about x)
# Objects stand upright: the normalised frame's +Y up turned to the world's +Z up (a quarter turn
# about x); sim_node's load_object accepts that times a yaw about z.
UPRIGHT_Q = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))
_fresh_ids = itertools.count(1000)


class Case:
    """A generated message, the parts broken in it and a compact description (for reports)."""

    def __init__(self, msg, faults: frozenset = frozenset(), notes: list | None = None,
                 touch: str = "fresh") -> None:
        self.msg, self.faults, self.notes = msg, frozenset(faults), list(notes or [])
        self.touch = touch  # fresh | duplicate | any: how the test assigns the touch id

    def _repr_pretty_(self, printer, cycle) -> None:  # hypothesis' failure report
        printer.text(repr(self))

    def __repr__(self) -> str:
        return (f"{type(self.msg).__name__}(faults={sorted(self.faults)}, touch={self.touch}, "
                f"{', '.join(self.notes)})")


# ------------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """rclpy on a reserved domain (the nodes use the default context); meshes and session stores
    under a temporary TOUCHSDF_CACHE. Restores the environment afterwards."""
    import rclpy
    from ros_harness import DomainReservation

    reservation = DomainReservation()
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "TOUCHSDF_CACHE")}
    os.environ["ROS_DOMAIN_ID"] = str(reservation.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["TOUCHSDF_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    rclpy.init(domain_id=reservation.domain_id)
    try:
        yield tmp_path_factory.mktemp("files")
    finally:
        rclpy.try_shutdown()
        reservation.release()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _built(node):
    try:
        yield node
    finally:
        node.stop()
        node.destroy_node()


@pytest.fixture(scope="module")
def perception(ros):
    from touchsdf_perception.perception_node import PerceptionNode

    yield from _built(PerceptionNode())


@pytest.fixture(scope="module")
def recon(ros):
    """recon_node without its fit worker: the tests move queued patches into the reconstructor
    with session.absorb() (what the worker does), so no fit runs per accepted fuzz patch."""
    from touchsdf_recon.recon_node import ReconNode

    node = ReconNode()
    # the fit thread ends, the callbacks still queue; not node.stop(), which also refuses
    # every later fit (Reconstructor.request_stop) that these tests run by hand
    assert node.session.worker.stop(timeout_s=30.0), "recon_node's fit worker did not end"
    yield from _built(node)


@pytest.fixture(scope="module")
def sim(ros):
    from touchsdf_sim.sim_node import SimNode

    yield from _built(SimNode())


MESH_FILES = {
    "garbage.obj": b"\x00\xff garbage \x01\x02" * 50,
    "text.obj": b"hello\nnot a mesh\n",
    "empty.obj": b"",
    "garbage.stl": b"\x00" * 84 + b"\xff" * 10,
    "bad_header.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n",
    "points_only.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                       b"property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
    "nan_vertex.obj": b"v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    "bad_index.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    "degenerate.obj": b"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n",
}


@pytest.fixture(scope="module")
def mesh_files(ros):
    """A good closed mesh (bottle:1001, normalised frame) and broken ones, by name, in the cache
    (where recon_node may read ground truth); and good meshes it must refuse: one outside every
    allowed root, a link from inside the cache to it, and a path that climbs out of the cache."""
    from touchsdf_common.cache import cache_root
    from touchsdf_objects.objects import load_object, save_obj

    folder = cache_root() / "meshes"
    folder.mkdir(parents=True)
    good = load_object("bottle:1001")
    save_obj(folder / "good.obj", good.vertices, good.faces)
    for name, data in MESH_FILES.items():
        (folder / name).write_bytes(data)
    (folder / "a_folder.obj").mkdir()
    outside = ros / "outside.obj"
    save_obj(outside, good.vertices, good.faces)
    (folder / "link_outside.obj").symlink_to(outside)
    return {"good": folder / "good.obj", **{name: folder / name for name in MESH_FILES},
            "a_folder.obj": folder / "a_folder.obj", "missing.obj": folder / "missing.obj",
            "outside.obj": outside, "link_outside.obj": folder / "link_outside.obj",
            "climbs_out.obj": Path(f"{folder}/../../{ros.name}/outside.obj")}


# ------------------------------------------------------------------------------------ helpers
def rejections(node) -> Counter:
    with node.health._lock:
        return Counter(node.health.rejected)


def new_causes(before: Counter, after: Counter, ignore: frozenset = frozenset()) -> Counter:
    """Rejection causes whose counters moved between two snapshots."""
    return +Counter({k: after[k] - before.get(k, 0) for k in after if k not in ignore})


def outcome(causes: Counter, accepted_as: str) -> None:
    """Record what happened to one example (see --hypothesis-show-statistics)."""
    event("rejected: " + ", ".join(sorted(causes)) if causes else accepted_as)


def assert_one_named_cause(causes: Counter, what) -> None:
    assert sum(causes.values()) == 1, f"{what}: rejections {dict(causes)}"
    assert all(CAUSE.match(c) for c in causes), f"{what}: cause names {list(causes)}"


def broken(draw, kinds: tuple[str, ...]) -> frozenset:
    """Which parts of a message to break: none a third of the time, else one or two, so every
    check is reached with the rest of the message good (not only the first check in order)."""
    return frozenset(draw(st.one_of(st.just(set()),
                                    st.sets(st.sampled_from(kinds), min_size=1, max_size=2))))


def finite_or_special() -> st.SearchStrategy[float]:
    return st.one_of(st.floats(-2.0, 2.0), st.sampled_from([NAN, INF, -INF, 0.0, 1e300, -1e300]),
                     st.floats())


def quaternions() -> st.SearchStrategy[tuple[float, float, float, float]]:
    """Unit quaternions, ones within or just outside the 1e-3 tolerance, far off ones, NaN/inf."""
    def scaled(v, norm=1.0):
        v = np.asarray(v, float)
        n = np.linalg.norm(v)
        return tuple(float(x) for x in (v / n * norm if n > 1e-3 else (0.0, 0.0, 0.0, norm)))

    vec = st.tuples(*[st.floats(-1, 1)] * 4)
    return st.one_of(
        vec.map(scaled),
        st.tuples(vec, st.floats(0.9995, 1.0005)).map(lambda a: scaled(*a)),
        st.tuples(vec, st.sampled_from([0.0, 0.5, 0.998, 1.002, 2.0, 1e6])).map(lambda a: scaled(*a)),
        st.tuples(*[finite_or_special()] * 4),
    )


def bad_frame_ids() -> st.SearchStrategy[str]:
    return st.one_of(st.sampled_from(["", "map", "World", "world ", "/world", "world\x00"]),
                     st.text(max_size=12).filter(lambda t: t != "world"))


def set_pose(pose, position, orientation) -> None:
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = (float(v) for v in orientation)


def touch_kind(draw, faults: frozenset) -> str:
    return "any" if "touch_id" in faults else draw(st.sampled_from(["fresh"] * 4 + ["duplicate"]))


def assign_touch_id(case: Case, used: list[int]) -> None:
    """fresh: never used; duplicate: one accepted before (fresh if none yet); any: as drawn."""
    if case.touch == "fresh" or (case.touch == "duplicate" and not used):
        case.msg.touch_id = next(_fresh_ids)
    elif case.touch == "duplicate":
        case.msg.touch_id = used[-1]


# ------------------------------------------------------------------------------ perception
def dent(height: int, width: int) -> np.ndarray:
    """A penetration map of a sphere pressed into the skin's centre (metres, float32)."""
    yy, xx = np.mgrid[0:height, 0:width]
    r2 = ((xx + 0.5 - width / 2) / max(width / 2, 1)) ** 2 + (
        (yy + 0.5 - height / 2) / max(height / 2, 1)) ** 2
    return np.clip(0.002 - 0.006 * r2, 0.0, None).astype(np.float32)


ITEMSIZE = {"32FC1": 4, "mono8": 1, "16UC1": 2, "64FC1": 8, "32FC3": 12, "rgb8": 3, "bgra8": 4}
IMAGE_FAULTS = ("encoding", "height", "width", "endian", "pixels", "step", "length", "depth")


def draw_image(draw, faults: frozenset, notes: list) -> Image:
    size = IMAGE_SIZE
    odd_sizes = st.sampled_from([0, 1, 2, size - 1, size + 1, size // 2, 2 * size])
    encoding = (draw(st.sampled_from(sorted(set(ITEMSIZE) - {"32FC1"}) + [""]))
                if "encoding" in faults else "32FC1")
    height = draw(odd_sizes) if "height" in faults else size
    width = draw(odd_sizes) if "width" in faults else size
    big_endian = "endian" in faults
    pixels = dent(height, width)
    notes.append(f"image {encoding!r} {height}x{width}{' big-endian' if big_endian else ''}")
    if "depth" in faults:
        factor = draw(st.sampled_from([0.0, -1.0, 12.0, 1e6, 1e-30]))
        pixels *= factor
        notes.append(f"depth x{factor:g}")
    if "pixels" in faults:
        specials = draw(st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(
            [NAN, INF, -INF, -1e-4, 0.05, 3e38])), min_size=1, max_size=3))
        for index, value in specials:
            if pixels.size:
                pixels.flat[index % pixels.size] = value
        notes.append(f"pixels {[v for _, v in specials]}")
    itemsize = ITEMSIZE.get(encoding, 4)
    if encoding == "32FC1":
        rows = pixels.astype(">f4" if big_endian else "<f4").view(np.uint8)
    elif encoding == "mono8":
        with np.errstate(over="ignore", invalid="ignore"):
            rows = np.clip(np.nan_to_num(pixels) * 1e5, 0, 255).astype(np.uint8)
    else:
        rows = np.zeros((height, width * itemsize), np.uint8)
    rows = rows.reshape(height, width * itemsize)
    row = width * itemsize
    step = row
    if "step" in faults:
        step = draw(st.sampled_from([row + 3, row + 16, max(row - 1, 0), 0, 2**32 - 1]))
        if row <= step < row + 64:  # padded rows, laid out as declared: valid
            rows = np.concatenate([rows, np.zeros((height, step - row), np.uint8)], axis=1)
        notes.append(f"step {step} (row {row})")
    data = rows.tobytes()
    if "length" in faults:
        data = draw(st.sampled_from([data[:-5], data + b"\x00" * 7, b"", data[: len(data) // 2]]))
        notes.append(f"{len(data)} data bytes")
    msg = Image(height=height, width=width, encoding=encoding, is_bigendian=big_endian, step=step)
    msg.data = array.array("B", data)
    return msg


@st.composite
def contacts(draw) -> Case:
    faults = broken(draw, ("touch_id", "frame", "in_contact", "position", "orientation")
                    + IMAGE_FAULTS)
    case = Case(TactileContact(), faults, touch=touch_kind(draw, faults))
    msg = case.msg
    msg.touch_id = draw(st.integers(0, 2**32 - 1))
    msg.object_id = draw(st.sampled_from([OBJECT_ID, OBJECT_ID, "", "mug:1003", "\u00e9\x00"]))
    msg.mean_intensity = draw(st.floats(width=32))
    msg.in_contact = "in_contact" not in faults
    msg.header.frame_id = draw(bad_frame_ids()) if "frame" in faults else "world"
    msg.image = draw_image(draw, faults, case.notes)
    position = draw(st.tuples(*[finite_or_special()] * 3)) if "position" in faults else SENSOR_XYZ
    orientation = draw(quaternions()) if "orientation" in faults else DOWN
    set_pose(msg.sensor_pose, position, orientation)
    case.notes.append(f"frame {msg.header.frame_id!r}, position {position}, q {orientation}")
    return case


def good_contact(touch_id: int = 0) -> TactileContact:
    msg = TactileContact(touch_id=touch_id, object_id=OBJECT_ID, in_contact=True,
                         mean_intensity=20.0)
    msg.header.frame_id = "world"
    msg.image = tm.array_to_image(dent(IMAGE_SIZE, IMAGE_SIZE))
    set_pose(msg.sensor_pose, SENSOR_XYZ, DOWN)
    return msg


def contact_case(notes: str, **changes) -> Case:
    """A regression example: the good contact with some changes applied."""
    msg = good_contact()
    for key, value in changes.items():
        if key == "pixel":
            image = dent(IMAGE_SIZE, IMAGE_SIZE)
            image[128, 128] = value
            msg.image = tm.array_to_image(image)
        elif key == "position":
            set_pose(msg.sensor_pose, value, DOWN)
    return Case(msg, frozenset(changes), [notes])


def assert_usable_contact(node, msg) -> None:
    """What perception accepted must be a contact it can turn into a patch."""
    assert msg.header.frame_id == node.frame_id
    assert msg.image.encoding == "32FC1"
    image = tm.image_to_array(msg.image)
    assert image.shape == (node.image_size, node.image_size)
    assert np.isfinite(image).all() and image.min() >= 0 and image.max() > 0
    assert msg.in_contact
    pose = tm.pose_to_matrix(msg.sensor_pose)  # finite, unit quaternion
    assert np.abs(pose[:3, 3]).max() < 1e30


PERCEPTION_WORKER_CAUSES = frozenset({"inference_error", "empty_patch"})


def test_perception_accepts_or_counts_each_contact_and_still_processes_a_good_one(perception):
    """Each fuzzed contact is queued or counted under one cause; then the worker has processed
    every accepted one and a known-good contact is still published."""
    node = perception
    accepted_touches: list[tuple[str, int]] = []

    @settings(max_examples=250, **FUZZ)
    @given(case=contacts())
    # regressions: the inference thread died publishing these patches (float32 overflow to inf)
    @example(case=contact_case("penetration 3e38 m", pixel=3e38))
    @example(case=contact_case("sensor 1e300 m away", position=(1e300, 0.0, 0.2)))
    def fuzz(case):
        msg = case.msg
        assign_touch_id(case, [t for o, t in accepted_touches if o == msg.object_id])
        received, before = node.health.counts["received"], rejections(node)
        was = node.accepted(msg.object_id, msg.touch_id)
        node._on_contact(msg)
        assert node.health.counts["received"] == received + 1
        causes = new_causes(before, rejections(node), PERCEPTION_WORKER_CAUSES)
        accepted = node.accepted(msg.object_id, msg.touch_id) and not was
        outcome(causes, "queued")
        if accepted:
            assert not causes, f"queued and rejected ({dict(causes)})"
            assert_usable_contact(node, msg)
            accepted_touches.append((msg.object_id, msg.touch_id))
        else:
            assert_one_named_cause(causes, case)
        assert node.worker.is_alive(), ("the inference thread died (see the thread exception "
                                        "warning)")

    published_before = node.health.counts["published"]
    fuzz()

    def settled() -> bool:
        done = (node.health.counts["published"] - published_before
                + node.health.rejected["empty_patch"] + node.health.rejected["inference_error"]
                + node.health.rejected["publish_error"])
        return node.queue_depth() == 0 and done >= len(set(accepted_touches))

    deadline = time.monotonic() + 60
    while not settled() and time.monotonic() < deadline and node.worker.is_alive():
        time.sleep(0.05)
    assert node.worker.is_alive(), (
        "the inference thread died on a contact the callback accepted (see the thread exception "
        "warning): the callback must reject what inference or publishing cannot handle")
    assert settled(), "the inference worker did not process the accepted contacts"
    assert node.health.rejected["inference_error"] == 0, (
        f"a contact the callback accepted failed in inference: {node.health.last_error}")
    assert node.health.rejected["publish_error"] == 0, (
        f"a patch of an accepted contact could not be published: {node.health.last_error}")
    published = node.health.counts["published"]
    before = rejections(node)
    node._on_contact(good_contact(touch_id=next(_fresh_ids)))
    assert not new_causes(before, rejections(node)), node.health.last_error
    deadline = time.monotonic() + 30
    while node.health.counts["published"] == published and time.monotonic() < deadline:
        time.sleep(0.05)
    assert node.health.counts["published"] == published + 1, node.health.last_error


# ---------------------------------------------------------------------------------- recon
def good_object_info(mesh_uri: str = "", object_id: str = OBJECT_ID) -> ObjectInfo:
    msg = ObjectInfo(object_id=object_id, category="bottle", scale=OBJECT_SCALE,
                     mesh_uri=mesh_uri)
    msg.header.frame_id = "world"
    set_pose(msg.pose, OBJECT_XYZ, UPRIGHT_Q)
    return msg


def patch_points(n: int, seed: int = 0) -> np.ndarray:
    """(n, 7) x, y, z, normals, sdf=0 on a sphere of radius 5 cm around the object's centre."""
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n, 3)) * [0.3, 0.3, 1.0] + [0, 0, 2]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = np.asarray(OBJECT_XYZ) + 0.05 * normals
    return np.concatenate([points, normals, np.zeros((n, 1))], axis=1).astype(np.float32)


CLOUD_NAMES = ("x", "y", "z", "normal_x", "normal_y", "normal_z", "sdf")
CLOUD_FAULTS = ("count", "values", "layout", "point_step", "shape", "row_step", "length",
                "endian", "dense")


def draw_cloud(draw, faults: frozenset, notes: list) -> PointCloud2:
    n = draw(st.sampled_from([0, 1, 3, 1000, 20000])) if "count" in faults else 200
    values = patch_points(n, draw(st.integers(0, 3))).astype(np.float64)
    notes.append(f"{n} points")
    if "values" in faults and n:
        corruption = draw(st.sampled_from([
            "nan", "inf", "far", "half_far", "few_far", "huge", "zero_normals", "long_normals",
            "normals_nan", "sdf_nan", "sdf_inf", "sdf_huge", "sdf_offsets"]))
        k = draw(st.integers(0, n - 1))
        column = draw(st.integers(0, 2))
        notes.append(f"values {corruption} (point {k}, column {column})")
        if corruption == "nan":
            values[k, column] = NAN
        elif corruption == "inf":
            values[k, column] = -INF
        elif corruption == "normals_nan":
            values[k, 3 + column] = NAN
        elif corruption == "far":
            values[:, :3] += 5.0
        elif corruption == "half_far":
            values[: n // 2, :3] += 5.0
        elif corruption == "few_far":
            values[:k, :3] += 5.0
        elif corruption == "huge":
            values[k, :3] = 3e38
        elif corruption == "zero_normals":
            values[: k + 1, 3:6] = 0.0
        elif corruption == "long_normals":
            values[:, 3:6] *= 1e3
        elif corruption == "sdf_nan":
            values[k, 6] = NAN
        elif corruption == "sdf_inf":
            values[k, 6] = INF
        elif corruption == "sdf_huge":
            values[:, 6] = 1e30
        elif corruption == "sdf_offsets":
            values[:, 6] = draw(st.sampled_from([0.001, -0.002, 0.5]))

    layout = draw(st.sampled_from([
        "float64", "no_sdf", "no_normals", "no_x", "duplicate_name", "bad_datatype", "count_2",
        "count_0", "offset_out", "extra_field", "shuffled", "int16", "uint8"])) \
        if "layout" in faults else "plain"
    notes.append(f"layout {layout}")
    code, datatype = {"float64": ("f8", PointField.FLOAT64), "int16": ("i2", PointField.INT16),
                      "uint8": ("u1", PointField.UINT8)}.get(layout, ("f4", PointField.FLOAT32))
    columns = list(range(7))
    if layout == "no_sdf":
        columns = columns[:6]
    elif layout == "no_normals":
        columns = columns[:3]
    elif layout == "no_x":
        columns = columns[1:]
    elif layout == "shuffled":
        columns = draw(st.permutations(columns))
    size = np.dtype(code).itemsize
    fields = [PointField(name=CLOUD_NAMES[c], offset=size * i, datatype=datatype, count=1)
              for i, c in enumerate(columns)]
    point_step = size * len(columns)
    if layout == "duplicate_name":
        fields[1].name = "x"
    elif layout == "bad_datatype":
        fields[draw(st.integers(0, len(fields) - 1))].datatype = draw(st.sampled_from([0, 9, 200]))
    elif layout in ("count_2", "count_0"):
        fields[draw(st.integers(0, len(fields) - 1))].count = 2 if layout == "count_2" else 0
    elif layout == "offset_out":
        fields[-1].offset = point_step + 4
    elif layout == "extra_field":
        fields.append(PointField(name="intensity", offset=point_step, datatype=PointField.UINT8,
                                 count=1))
        point_step += 4
    big_endian = "endian" in faults
    record = np.dtype({"names": [f"c{i}" for i in range(len(columns))],
                       "formats": [(">" if big_endian else "<") + code] * len(columns),
                       "offsets": [size * i for i in range(len(columns))],
                       "itemsize": point_step})
    packed = np.zeros(n, record)
    with np.errstate(invalid="ignore", over="ignore"):
        for i, c in enumerate(columns):
            packed[f"c{i}"] = values[:, c]
    data = packed.tobytes()

    declared_step = point_step
    if "point_step" in faults:
        declared_step = draw(st.sampled_from([max(point_step - 4, 0), 0, point_step + 4, 1]))
        notes.append(f"point_step {declared_step} (real {point_step})")
    height, width = 1, n
    if "shape" in faults:
        shape = draw(st.sampled_from(["height_0", "two_rows", "huge", "plus_one", "width_0"]))
        if shape == "height_0":
            height = 0
        elif shape == "two_rows" and n % 2 == 0:
            height, width = 2, n // 2
        elif shape == "huge":
            width = 2**31 - 1
        elif shape == "plus_one":
            width = n + 1
        elif shape == "width_0":
            width = 0
        notes.append(f"{height}x{width}")
    declared_row = declared_step * width
    if "row_step" in faults:
        declared_row = draw(st.sampled_from([max(declared_row - 1, 0), declared_row + 8, 0]))
        notes.append(f"row_step {declared_row}")
    declared_row = min(declared_row, 2**32 - 1)
    if "length" in faults:
        data = draw(st.sampled_from([data[:-3], data + b"\x00" * 5, b"", data[: len(data) // 2]]))
        notes.append(f"{len(data)} data bytes")
    msg = PointCloud2(height=height, width=width, fields=fields, is_bigendian=big_endian,
                      point_step=declared_step, row_step=declared_row,
                      is_dense="dense" not in faults)
    msg.data = array.array("B", data)
    return msg


@st.composite
def patches(draw) -> Case:
    faults = broken(draw, ("touch_id", "object_id", "frame", "sensor_pose") + CLOUD_FAULTS)
    case = Case(LocalSurface(), faults, touch=touch_kind(draw, faults))
    msg = case.msg
    msg.touch_id = draw(st.integers(0, 2**32 - 1))
    msg.object_id = draw(st.one_of(st.sampled_from(["", "mug:9", OBJECT_ID + " "]),
                                   st.text(max_size=12))) if "object_id" in faults else OBJECT_ID
    msg.method = draw(st.sampled_from(["cnn", "analytic", "", "???"]))
    msg.inference_time = draw(st.floats(width=32))
    msg.header.frame_id = draw(bad_frame_ids()) if "frame" in faults else "world"
    msg.points = draw_cloud(draw, faults, case.notes)
    if "sensor_pose" in faults:  # informational for recon: any value must be harmless
        set_pose(msg.sensor_pose, draw(st.tuples(*[finite_or_special()] * 3)), draw(quaternions()))
    else:
        set_pose(msg.sensor_pose, SENSOR_XYZ, DOWN)
    case.notes.append(f"frame {msg.header.frame_id!r}, object {msg.object_id!r}")
    return case


def good_patch(touch_id: int, points: np.ndarray | None = None,
               object_id: str = OBJECT_ID) -> LocalSurface:
    msg = LocalSurface(touch_id=touch_id, object_id=object_id, method="analytic")
    msg.header.frame_id = "world"
    msg.points = tm.array_to_pointcloud2(patch_points(300, seed=touch_id % 7)
                                         if points is None else points)
    set_pose(msg.sensor_pose, SENSOR_XYZ, DOWN)
    return msg


def patch_case(notes: str, column: int, value: float) -> Case:
    """A regression example: the good patch with one value changed (packed by hand: the
    conversion helper refuses to write NaN)."""
    msg = good_patch(0)
    points = patch_points(300)
    points[7, column] = value
    msg.points.data = array.array("B", points.astype("<f4").tobytes())
    return Case(msg, frozenset({"values"}), [notes])


def absorb(node) -> int:
    return node.session.absorb()  # what the fit worker does with the queue


def ensure_object(node, msg: ObjectInfo) -> None:
    before = node.health.counts["objects"] + node.health.counts["objects_repeated"]
    node._on_object(msg)
    assert node.session.object is not None and node.session.object.object_id == msg.object_id
    assert node.health.counts["objects"] + node.health.counts["objects_repeated"] == before + 1, \
        node.health.last_error


def assert_usable_patch(node, touch_id: int) -> None:
    stored = node.recon.patches[touch_id]
    assert len(stored.points) > 0
    for name in ("points", "normals", "sdf"):
        assert np.isfinite(getattr(stored, name)).all(), f"stored {name} of touch {touch_id}"
    assert np.abs(stored.points).max() <= node.recon.config.patches.box_half_extent


def test_recon_accepts_or_counts_each_patch_and_still_reconstructs(recon, mesh_files):
    """Each fuzzed patch is queued and stored, or counted under one cause (in the callback or
    when the worker absorbs it); then good patches of a new object still make a reconstruction
    with a mesh and a CD."""
    node = recon

    @settings(max_examples=250, **FUZZ)
    @given(case=patches())
    # regression: a NaN in the (optional) sdf field passed _on_patch and raised in the worker
    @example(case=patch_case("sdf NaN", 6, NAN))
    def fuzz(case):
        msg = case.msg
        ensure_object(node, good_object_info())
        assign_touch_id(case, list(node.recon.patches))
        received, before = node.health.counts["received"], rejections(node)
        queued = node.session.queued()
        node._on_patch(msg)
        assert node.health.counts["received"] == received + 1
        causes = new_causes(before, rejections(node))
        assert (node.session.queued() == queued + 1) != bool(causes), dict(causes)
        stored = set(node.recon.patches)
        added = absorb(node)
        causes = new_causes(before, rejections(node))
        assert "absorb_error" not in causes, (
            f"an accepted patch failed in the worker ({node.health.last_error}): _on_patch must "
            "reject what the reconstructor cannot take")
        outcome(causes, "stored")
        if added:
            assert added == 1 and not causes, f"stored and rejected ({dict(causes)})"
            assert set(node.recon.patches) - stored == {msg.touch_id}
            assert_usable_patch(node, msg.touch_id)
        else:
            assert_one_named_cause(causes, case)

    fuzz()
    ensure_object(node, good_object_info(mesh_files["good"].as_uri(), object_id="fuzz:final"))
    assert node.session.object.mesh_uri == mesh_files["good"].as_uri()
    assert node.session.ground_truth is not None
    before = rejections(node)
    ids = [next(_fresh_ids) for _ in range(3)]
    for touch_id in ids:
        node._on_patch(good_patch(touch_id, object_id="fuzz:final"))
    assert absorb(node) == 3 and not new_causes(before, rejections(node)), node.health.last_error
    assert node.session.update(refit=True) is not None
    msg = node.last_published
    assert msg.num_touches == len(node.recon.patches) >= 3 and set(ids) <= set(msg.touch_ids)
    assert len(msg.mesh.triangles) > 0 and math.isfinite(msg.chamfer_distance)


@st.composite
def object_infos(draw, files) -> Case:
    bad_uris = ["file:///nonexistent/mesh.obj", "file://", "http://example.com/mesh.obj",
                "relative.obj", "file:///dev/null"]
    bad_uris += [files[k].as_uri() for k in files
                 if k not in ("good", "missing.obj", "climbs_out.obj")]
    bad_uris += [f"file://{files['climbs_out.obj']}", "file:///etc/hostname"]
    faults = broken(draw, ("object_id", "frame", "scale", "position", "orientation", "mesh_uri",
                           "mesh_uri"))
    msg = ObjectInfo()
    msg.object_id = draw(st.one_of(st.sampled_from(["", "fuzz:other"]), st.text(max_size=12))) \
        if "object_id" in faults else OBJECT_ID
    msg.category = draw(st.sampled_from(["bottle", "unknown", "", "??"]))
    msg.scale = draw(st.one_of(st.sampled_from([0.15, 0.0, -0.2, NAN, INF, -INF, 5e-324, 1e-300,
                                                1e300]), st.floats())) \
        if "scale" in faults else OBJECT_SCALE
    msg.mesh_uri = draw(st.one_of(st.sampled_from(bad_uris), st.text(max_size=20))) \
        if "mesh_uri" in faults else draw(st.sampled_from(["", files["good"].as_uri()]))
    msg.header.frame_id = draw(bad_frame_ids()) if "frame" in faults else "world"
    position = draw(st.tuples(*[finite_or_special()] * 3)) if "position" in faults else OBJECT_XYZ
    orientation = draw(quaternions()) if "orientation" in faults else UPRIGHT_Q
    set_pose(msg.pose, position, orientation)
    return Case(msg, faults, [f"id {msg.object_id!r}, scale {msg.scale}, uri {msg.mesh_uri!r}, "
                              f"frame {msg.header.frame_id!r}, {position}, {orientation}"])


def outside_the_cache(uri: str) -> bool:
    """Whether recon_node must refuse a mesh URI's ground truth (not a local file in the cache)."""
    from touchsdf_common.cache import cache_root

    if not uri or "\x00" in uri:  # no URI; a NUL byte makes no path at all (a bad object)
        return False
    if "://" in uri and not uri.startswith("file://"):
        return True
    return not Path(uri.removeprefix("file://")).resolve().is_relative_to(cache_root().resolve())


def test_recon_on_object_accepts_or_counts_each_object(recon, mesh_files):
    previous = good_object_info(object_id="fuzz:previous")

    def object_case(name: str) -> Case:
        return Case(good_object_info(mesh_files[name].as_uri()), frozenset({"mesh_uri"}), [name])

    @settings(max_examples=120, **FUZZ)
    @given(case=object_infos(mesh_files))
    # regressions: meshes that load without error but are no usable ground truth (the metrics
    # then raised in every fit, so no reconstruction was ever published)
    @example(case=object_case("text.obj"))
    @example(case=object_case("points_only.ply"))
    @example(case=object_case("nan_vertex.obj"))
    def fuzz(case):
        node = recon
        msg = case.msg
        assume(msg.object_id != previous.object_id)
        ensure_object(node, previous)  # every example starts from another object: replayable
        objects, repeated = node.health.counts["objects"], node.health.counts["objects_repeated"]
        refused = node.health.counts["ground_truth_refused"]
        before = rejections(node)
        node._on_object(msg)
        causes = new_causes(before, rejections(node))
        new = node.health.counts["objects"] - objects
        refused = node.health.counts["ground_truth_refused"] - refused
        assert node.health.counts["objects_repeated"] == repeated
        outcome(causes, "accepted" + (" without the refused ground truth" if refused else
                                      " with ground truth" if new and msg.mesh_uri else ""))
        if outside_the_cache(msg.mesh_uri) and not causes:  # any other fault is rejected first
            assert refused == 1 and node.session.ground_truth is None, (
                f"{msg.mesh_uri!r} lies outside the cache: its ground truth must be refused")
        if new:
            assert new == 1 and not causes, f"accepted and rejected ({dict(causes)})"
            assert (node.session.object.object_id, node.session.object.mesh_uri) == (
                msg.object_id, msg.mesh_uri)
            if msg.mesh_uri and not refused:  # a usable ground truth, or the object is refused
                vertices, faces = node.session.ground_truth
                assert len(faces) > 0 and np.isfinite(vertices).all(), msg.mesh_uri
                assert faces.min() >= 0 and faces.max() < len(vertices)
        else:
            assert_one_named_cause(causes, case)

    fuzz()


def test_a_repeated_object_keeps_its_touches_and_takes_a_new_ground_truth(recon, mesh_files):
    node = recon
    ensure_object(node, good_object_info(object_id="fuzz:other"))
    ensure_object(node, good_object_info())  # a new session of the patches' object, no truth
    assert node.session.ground_truth is None
    node._on_patch(good_patch(1))
    absorb(node)
    assert 1 in node.recon.patches, node.health.last_error
    node._on_object(good_object_info(mesh_files["good"].as_uri()))
    assert node.session.ground_truth is not None, "the repeat's ground truth must be taken"
    assert 1 in node.recon.patches, "a repeated placement must keep the session's touches"


@settings(max_examples=40, **FUZZ)
@given(max_candidates=st.integers(0, 2**32 - 1), min_touches=st.integers(0, 2**32 - 1))
def test_recon_answers_every_suggest_touch_request(recon, mesh_files, max_candidates,
                                                   min_touches):
    """Whatever is asked, recon answers at once: candidates from its last fit, or why not."""
    node = recon
    if node.session.suggestion is None:  # a fit of an earlier test, or a fresh one
        ensure_object(node, good_object_info(mesh_files["good"].as_uri(), object_id="fuzz:final"))
        for _ in range(2):
            node._on_patch(good_patch(next(_fresh_ids), object_id="fuzz:final"))
        node.session.update()
    assert node.session.suggestion is not None, node.health.last_error
    request = SuggestTouch.Request(max_candidates=max_candidates, min_touches=min_touches)
    response = node._on_suggest_touch(request, SuggestTouch.Response())
    have = node.session.suggestion.num_touches
    if min_touches > have:
        assert not response.success and "ask again" in response.message
        return
    if not len(node.session.suggestion.points):  # a fit can leave none: every candidate
        # touched or failing the approach tests (3 of 7 pairs of the patches below leave
        # none, 1-8 the others); "no candidate left" is the answer then
        assert not response.success and "no candidate" in response.message, response.message
        return
    assert response.success, response.message
    n = len(response.points)
    assert 1 <= n <= (max_candidates or node.get_parameter("suggestions").value)
    assert len(response.normals) == len(response.scores) == len(response.surface_std) == n
    assert response.num_touches == have and response.header.frame_id == node.frame_id
    assert all(math.isfinite(v) for v in response.scores)


# ------------------------------------------------------------------------------------ sim
@st.composite
def suggestions(draw) -> Case:
    """SuggestTouch answers as a (possibly broken) recon peer might send them."""
    faults = broken(draw, ("point", "normal", "lengths", "std"))
    n = draw(st.integers(1, 4))
    near = st.tuples(st.floats(0.3, 0.5), st.floats(-0.1, 0.1), st.floats(0.02, 0.2))
    points = [draw(st.tuples(*[finite_or_special()] * 3)) if "point" in faults else draw(near)
              for _ in range(n)]
    normals = [draw(st.one_of(st.sampled_from([(0.0, 0.0, 0.0), (NAN, 0.0, 1.0), (0.0, INF, 0.0)]),
                              st.tuples(*[finite_or_special()] * 3)))
               if "normal" in faults else draw(st.tuples(st.floats(-1, 1), st.floats(-1, 1),
                                                         st.floats(0.2, 1)))
               for _ in range(n)]
    std = [draw(st.sampled_from([NAN, INF, -1.0, 0.0, 1e30])) if "std" in faults else 0.002
           for _ in range(n)]
    if "lengths" in faults:
        which = draw(st.sampled_from(["points", "normals", "std", "empty"]))
        if which == "empty":
            points, normals, std = [], [], []
        else:
            {"points": points, "normals": normals, "std": std}[which].pop()
    msg = SuggestTouch.Response(success=True, num_touches=1)
    from geometry_msgs.msg import Point, Vector3

    msg.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in points]
    msg.normals = [Vector3(x=float(a), y=float(b), z=float(c)) for a, b, c in normals]
    msg.surface_std = [float(v) for v in std]
    msg.scores = [1.0] * len(points)
    return Case(msg, faults, [f"{len(points)} points, {len(normals)} normals, {len(std)} std"])


@settings(max_examples=40, **FUZZ)
@given(case=suggestions())
def test_sim_tries_or_counts_each_suggestion(sim, case):
    """A suggestion from a peer is tried (best first) or counted as bad; either way sim goes on
    with a touch (a random one when no suggested target works) and nothing escapes."""
    node = sim
    before = rejections(node)
    next_id = node.session.next_touch_id
    result, msg = node._touch_suggested(case.msg)
    causes = new_causes(before, rejections(node))
    outcome(causes, "touched" if msg is not None else "skipped")
    assert set(causes) <= {"bad_suggestion"}, causes
    if msg is not None:
        assert node.session.next_touch_id == next_id + 1 and msg.in_contact
    else:
        assert not result.ok and result.skip_reason and node.session.next_touch_id == next_id


def test_sim_refuses_a_nonfinite_or_mismatched_suggestion_by_name(sim):
    from geometry_msgs.msg import Point, Vector3

    node = sim
    bad = SuggestTouch.Response(success=True, points=[Point(x=NAN)], normals=[Vector3(z=1.0)],
                                surface_std=[0.001], scores=[1.0])
    before = rejections(node)
    node._touch_suggested(bad)
    assert new_causes(before, rejections(node)) == Counter({"bad_suggestion": 1})
    short = SuggestTouch.Response(success=True, points=[Point(x=0.4, z=0.1)], normals=[],
                                  surface_std=[0.001], scores=[1.0])
    before = rejections(node)
    node._touch_suggested(short)
    assert new_causes(before, rejections(node)) == Counter({"bad_suggestion": 1})


@st.composite
def touch_requests(draw) -> Case:
    faults = broken(draw, ("point", "normal", "normal"))
    request = Touch.Request(random=draw(st.sampled_from([True, False, False])))
    near = st.tuples(st.floats(0.3, 0.5), st.floats(-0.1, 0.1), st.floats(0.0, 0.25))
    point = draw(st.tuples(*[finite_or_special()] * 3)) if "point" in faults else draw(near)
    direction = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.2, 1))
    normal = draw(st.one_of(st.sampled_from([
        (0.0, 0.0, 0.0), (1e-10, 0.0, 0.0), (1e300, 1e300, 0.0), (1e-320, 0.0, 0.0),
        (NAN, 0.0, 1.0), (0.0, INF, 0.0), (0.0, 0.0, -1.0)]), st.tuples(*[finite_or_special()] * 3))
    ) if "normal" in faults else draw(direction)
    request.target_point.x, request.target_point.y, request.target_point.z = point
    request.target_normal.x, request.target_normal.y, request.target_normal.z = normal
    return Case(request, faults, [f"random {request.random}, point {point}, normal {normal}"])


def touch_case(point, normal) -> Case:
    request = Touch.Request(random=False)
    request.target_point.x, request.target_point.y, request.target_point.z = point
    request.target_normal.x, request.target_normal.y, request.target_normal.z = normal
    return Case(request, frozenset({"normal"}), [f"point {point}, normal {normal}"])


@settings(max_examples=60, **FUZZ)
@given(case=touch_requests())
# regression: |normal| overflows to inf, passes the node's check, then touch() raised
@example(case=touch_case((0.4, 0.0, 0.1), (0.0, 0.0, 1e300)))
# regression: a finite 1e300 m target reached the IK, whose pose error overflowed (warned)
@example(case=touch_case((0.4, 0.0, 1e300), (1e300, 0.0, 1.0)))
def test_sim_touch_service_answers_or_counts_each_request(sim, case):
    node = sim
    before, skipped = rejections(node), node.health.counts["skipped"]
    next_id = node.session.next_touch_id
    response = node._on_touch(case.msg, Touch.Response())
    causes = new_causes(before, rejections(node))
    outcome(causes, "touched" if response.success else "skipped")
    if response.success:
        assert not causes and node.session.next_touch_id == next_id + 1
        assert response.contact.touch_id == next_id and response.contact.in_contact
        tm.pose_to_matrix(response.contact.sensor_pose)
        assert tm.image_to_array(response.contact.image).max() > 0
    else:
        assert response.message, "a refused or skipped touch must say why"
        assert node.session.next_touch_id == next_id
        if node.health.counts["skipped"] == skipped:
            assert_one_named_cause(causes, case)
        else:
            assert node.health.counts["skipped"] == skipped + 1 and not causes


def yaw_upright(yaw: float) -> tuple[float, float, float, float]:
    """A yaw about world z times the +Y-up -> +Z-up quarter turn about x (x, y, z, w)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    ax, aw = UPRIGHT_Q[0], UPRIGHT_Q[3]
    return (cy * ax, sy * ax, sy * aw, cy * aw)  # (0, 0, sy, cy) * (ax, 0, 0, aw)


@st.composite
def load_requests(draw, files) -> Case:
    bad_specs = ["teapot:7", "mug:-1", "mug:abc", "mug:", ":1", "", " ", "\x00", "x" * 5000,
                 "/" + "y" * 300 + ".obj", "pybullet:nosuch", "shapenet:/nonexistent/model",
                 "file:", "file:/nonexistent.obj", "/dev/null", "."]
    bad_specs += [str(files[k]) for k in ("garbage.obj", "text.obj", "empty.obj", "bad_header.ply",
                                          "points_only.ply", "degenerate.obj", "a_folder.obj")]
    faults = broken(draw, ("spec", "spec", "scale", "position", "orientation"))
    request = LoadObject.Request()
    request.object_spec = draw(st.one_of(st.sampled_from(bad_specs), st.text(max_size=16))) \
        if "spec" in faults else draw(st.sampled_from(["mug:1003", "bottle:1001", "jar:1002"]))
    request.scale = draw(st.one_of(st.sampled_from([-1.0, NAN, INF, 1e300, 1e-300, 0.005, 3.0,
                                                    1e6]), st.floats())) \
        if "scale" in faults else draw(st.sampled_from([0.0, 0.2, 0.15]))
    request.use_default_pose = False if {"position", "orientation"} & faults else draw(
        st.booleans())
    position = draw(st.tuples(*[finite_or_special()] * 3)) if "position" in faults else draw(
        st.tuples(st.floats(0.3, 0.5), st.floats(-0.1, 0.1), st.floats(-1, 1)))
    orientation = draw(quaternions()) if "orientation" in faults else draw(
        st.floats(-math.pi, math.pi).map(yaw_upright))
    set_pose(request.pose, position, orientation)
    return Case(request, faults, [f"spec {request.object_spec[:40]!r}, scale {request.scale}, "
                                  f"default pose {request.use_default_pose}, {position}, "
                                  f"{orientation}"])


def load_case(spec: str, scale: float = 0.0, position=None) -> Case:
    request = LoadObject.Request(object_spec=spec, scale=scale, use_default_pose=position is None)
    set_pose(request.pose, position or (0.4, 0.0, 0.0), UPRIGHT_Q)
    return Case(request, frozenset({"spec"}), [f"{spec[:20]!r} scale {scale} at {position}"])


def test_sim_load_object_service_answers_or_counts_each_request_and_still_works(sim, mesh_files):
    """Each fuzzed load is answered (loaded) or refused under one cause, keeping the old object;
    then a moved load, a default-pose load and a touch still work."""
    @settings(max_examples=60, **FUZZ)
    @given(case=load_requests(mesh_files))
    # regressions: OSError (name too long) escaped; a 1e300 scale loaded and every later touch
    # raised; an object 1e300 m away loaded; refusals were not counted in /diagnostics
    @example(case=load_case("x" * 5000))
    @example(case=load_case("mug:1003", scale=1e300))
    @example(case=load_case("mug:1003", position=(1e300, 0.0, 0.0)))
    @example(case=load_case("teapot:7"))
    def fuzz(case):
        node = sim
        request = case.msg
        before = rejections(node)
        placement = node.session.placement
        response = node._on_load_object(request, LoadObject.Response())
        causes = new_causes(before, rejections(node))
        outcome(causes, "loaded")
        if response.success:
            assert not causes, f"loaded and rejected ({dict(causes)})"
            assert response.object.object_id == node.session.placement.object_id
            assert 0.01 <= response.object.scale <= 2.0, response.object.scale
            pose = tm.pose_to_matrix(response.object.pose)
            assert abs(pose[0, 3]) <= 2.0 and abs(pose[1, 3]) <= 2.0, pose[:3, 3]
        else:
            assert response.message, "a refused load must say why"
            assert_one_named_cause(causes, case)
            assert node.session.placement is placement, "a refused load keeps the old object"

    fuzz()
    # after the fuzzing the node still loads and touches
    node = sim
    moved = LoadObject.Request(object_spec="mug:1003", scale=0.05, use_default_pose=False)
    moved.pose.position.x, moved.pose.position.y = 1.9, -1.9
    moved.pose.orientation.x = moved.pose.orientation.w = 0.5 ** 0.5  # upright (+Y up -> +Z up)
    assert node._on_load_object(moved, LoadObject.Response()).success
    response = node._on_load_object(
        LoadObject.Request(object_spec="mug:1003", use_default_pose=True), LoadObject.Response())
    assert response.success, response.message
    placement = node.session.placement
    assert placement.scale == pytest.approx(node.get_parameter("scale").value), (
        "scale <= 0 must mean the node's scale parameter, not the last load's")
    assert placement.pose[0, 3] == pytest.approx(node.get_parameter("object_x").value), (
        "use_default_pose must put the object at the node's object_x/object_y, not the last pose")
    for _ in range(10):
        response = node._on_touch(Touch.Request(random=True), Touch.Response())
        if response.success:
            break
    assert response.success, response.message


# ------------------------------------------------------------------------------ tactile bridge
@pytest.fixture(scope="module")
def bridge(ros):
    from touchsdf_perception.tactile_bridge_node import TactileBridgeNode

    node = TactileBridgeNode()
    node._on_object(good_object_info())  # touches carry the operator's object id
    try:
        yield node
    finally:
        node.destroy_node()


_bridge_clock = itertools.count(1)  # seconds: every good frame a fresh, later stamp
BRIDGE_ENCODINGS = ("32FC1", "16UC1", "mono8", "mono16", "rgb8", "bgr8")
STAMP_FAULTS = ("stale_pose", "out_of_order", "pose_later")


def set_stamp(header, seconds: float) -> None:
    header.stamp.sec = int(seconds)
    header.stamp.nanosec = int(round((seconds - int(seconds)) * 1e9)) % 1_000_000_000


@st.composite
def driver_frames(draw) -> Case:
    """A PoseStamped and an Image as a driver sends them, some parts broken: the image (size,
    encoding, layout, pixels), the pose (NaN, not a rotation, another frame) or the stamps
    (the pose far from the image, an image older than the last one, a pose not yet sent)."""
    from geometry_msgs.msg import PoseStamped

    faults = broken(draw, ("frame", "position", "orientation") + IMAGE_FAULTS + STAMP_FAULTS)
    notes: list = []
    encoding = draw(st.sampled_from(BRIDGE_ENCODINGS)) if "encoding" not in faults else \
        draw(st.sampled_from(["64FC1", "32FC3", "bgra8", ""]))
    image = draw_image(draw, faults - {"encoding"}, notes)
    if encoding in BRIDGE_ENCODINGS[1:] and not faults & {
            "height", "width", "step", "length", "endian", "pixels", "depth"}:
        from touchsdf_msgs_py import array_to_image

        pixels = dent(IMAGE_SIZE, IMAGE_SIZE)
        data = {"16UC1": (pixels * 1e4).astype(np.uint16), "mono16": (pixels * 1e4).astype(
            np.uint16), "mono8": (pixels * 5e4).astype(np.uint8)}.get(encoding)
        if data is None:  # rgb8 / bgr8
            data = np.repeat((pixels * 5e4).astype(np.uint8)[..., None], 3, axis=2)
        image = array_to_image(data, encoding)
    else:
        image.encoding = encoding
    notes.append(f"encoding {encoding!r}")
    now = float(next(_bridge_clock))
    image_s = now - 5.0 if "out_of_order" in faults else now
    pose_s = image_s + (0.5 if "stale_pose" in faults else 0.0)
    pose = PoseStamped()
    pose.header.frame_id = draw(bad_frame_ids()) if "frame" in faults else "world"
    set_stamp(pose.header, now - 10.0 if "pose_later" in faults else pose_s)
    set_stamp(image.header, image_s)
    position = draw(st.tuples(*[finite_or_special()] * 3)) if "position" in faults else SENSOR_XYZ
    orientation = draw(quaternions()) if "orientation" in faults else DOWN
    set_pose(pose.pose, position, orientation)
    notes.append(f"pose {pose.header.frame_id!r} {position} {orientation}, stamps image "
                 f"{image_s} pose {pose_s}")
    return Case((pose, image), faults, notes)


def sensor_pose(stamp_s: float):
    """The good sensor pose (SENSOR_XYZ, facing down) in world, stamped ``stamp_s``."""
    from geometry_msgs.msg import PoseStamped

    pose = PoseStamped()
    pose.header.frame_id = "world"
    set_stamp(pose.header, stamp_s)
    set_pose(pose.pose, SENSOR_XYZ, DOWN)
    return pose


def press_and_release(node) -> None:
    """Three pressed frames of a 30 Hz stream and one released, each with its pose."""
    from touchsdf_msgs_py import array_to_image

    start = float(next(_bridge_clock))
    for k, pixels in enumerate([dent(IMAGE_SIZE, IMAGE_SIZE)] * 3
                               + [np.zeros((IMAGE_SIZE, IMAGE_SIZE), np.float32)]):
        now = start + k / 30.0  # a 30 Hz stream
        pose = sensor_pose(now)
        image = array_to_image(pixels)
        set_stamp(image.header, now)
        before = rejections(node)
        node._on_pose(pose)
        node._on_image(image)
        assert not new_causes(before, rejections(node)), node.health.last_error


def test_bridge_accepts_or_counts_each_driver_frame_and_still_makes_touches(bridge):
    """Every frame is taken in (to a touch or as a frame without contact), left waiting for
    its pose, or dropped with exactly one named cause; afterwards good frames still make a
    touch."""
    node = bridge

    @settings(max_examples=200, **FUZZ)
    @given(case=driver_frames())
    def fuzz(case):
        pose, image = case.msg
        before = rejections(node)
        received = node.health.counts["received"]
        handled = (node.health.counts["frames_without_contact"], node.health.counts["published"],
                   node.episodes.best)
        pending = len(node.pending)
        node._on_pose(pose)
        node._on_image(image)
        node._drain_pending(time.monotonic() + 10.0)  # nothing waits longer than pose_wait_s
        assert node.health.counts["received"] == received + 1
        causes = new_causes(before, rejections(node))
        taken = (node.health.counts["frames_without_contact"], node.health.counts["published"],
                 node.episodes.best) != handled
        outcome(causes, "taken in" if taken else "no cause")
        pose_bad = bool(case.faults & {"frame", "position", "orientation"})
        if taken:
            assert sum(causes.values()) <= int(pose_bad), f"taken in and rejected ({dict(causes)})"
        else:
            assert causes, f"{case}: neither taken in nor counted as dropped"
            assert all(CAUSE.match(c) for c in causes), f"{case}: cause names {list(causes)}"
            assert sum(causes.values()) <= 2, f"{case}: rejections {dict(causes)}"
        assert len(node.pending) <= pending + 1 and not node.pending, "a frame is still waiting"

    fuzz()
    node.episodes.take()
    published = node.health.counts["published"]
    press_and_release(node)
    assert node.health.counts["published"] == published + 1, "3 pressed frames + 1 released: " \
        f"one touch ({node.health.last_error})"


def test_a_starved_bridge_still_waits_for_the_pose_that_follows_its_image(ros, monkeypatch):
    """The simulator's release frame has its pose 18 ms after it, so the image waits. If the
    process is starved past pose_wait_s (a busy CI machine), the next timer tick is late and must
    not drop the image while its pose sits in the queue; ticks on time still drop an image whose
    pose never comes."""
    import types

    from geometry_msgs.msg import PoseStamped
    from touchsdf_msgs_py import array_to_image
    from touchsdf_perception.tactile_bridge_node import TIMER_PERIOD_S, TactileBridgeNode

    from touchsdf_perception import tactile_bridge_node

    wall = [1000.0]
    monkeypatch.setattr(tactile_bridge_node, "time", types.SimpleNamespace(
        monotonic=lambda: wall[0], perf_counter=time.perf_counter))
    node = TactileBridgeNode()
    try:
        node._on_object(good_object_info())
        wait_s = node.pose_wait_s

        def release_frame(stamp_s: float) -> PoseStamped:
            """Send the image now; return its pose (stamped 18 ms later) for the caller to send."""
            image = array_to_image(np.zeros((IMAGE_SIZE, IMAGE_SIZE), np.float32))
            set_stamp(image.header, stamp_s)
            node._on_image(image)
            assert len(node.pending) == 1, "the image must wait for its pose"
            return sensor_pose(stamp_s + 0.018)

        node._last_tick = wall[0]
        pose = release_frame(float(next(_bridge_clock)))
        wall[0] += wait_s + 0.1  # starved: the first tick comes after pose_wait_s
        node._on_timer()
        assert len(node.pending) == 1, "a late tick dropped an image whose pose was queued"
        node._on_pose(pose)
        assert not node.pending and node.health.counts["frames_without_contact"] == 1
        assert not rejections(node), node.health.last_error

        release_frame(float(next(_bridge_clock)))  # its pose never comes
        for _ in range(round(wait_s / TIMER_PERIOD_S) + 3):  # ticks on time past pose_wait_s
            wall[0] += TIMER_PERIOD_S
            node._on_timer()
        assert not node.pending and rejections(node)["no_pose_within_tolerance"] == 1, (
            "ticks on time must drop an image whose pose does not come within pose_wait_s")
    finally:
        node.destroy_node()


def test_bridge_holds_touches_until_an_object_info_names_the_object(ros):
    from touchsdf_perception.tactile_bridge_node import TactileBridgeNode

    node = TactileBridgeNode()
    try:
        press_and_release(node)
        press_and_release(node)
        assert node.health.counts["published"] == 0 and len(node.waiting_for_object) == 2
        node._on_object(good_object_info(object_id="fuzz:held"))
        assert node.health.counts["published"] == 2 and not node.waiting_for_object
        assert node.touch_ids == {"fuzz:held": 2}, "held touches are numbered from 0"
    finally:
        node.destroy_node()
