"""touchsdf_msgs_py conversions: exact round trips and a clear ValueError for each malformed input."""

from __future__ import annotations

import array

import numpy as np
import pytest
import touchsdf_msgs_py as tm
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from sensor_msgs.msg import Image, PointCloud2, PointField


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


# ---------------------------------------------------------------------------------------- Image
@pytest.mark.parametrize("dtype,encoding", [(np.float32, "32FC1"), (np.uint8, "mono8")])
def test_image_round_trip_is_exact(dtype, encoding):
    rng = np.random.default_rng(0)
    image = (rng.random((256, 256)) * 200).astype(dtype)
    msg = tm.array_to_image(image)
    assert msg.encoding == encoding and (msg.height, msg.width) == (256, 256)
    np.testing.assert_array_equal(tm.image_to_array(msg), image)


def test_image_with_row_padding_and_big_endian_decodes():
    image = np.arange(12, dtype=np.float32).reshape(3, 4)
    msg = Image(height=3, width=4, encoding="32FC1", is_bigendian=1, step=20)
    rows = np.zeros((3, 20), np.uint8)
    rows[:, :16] = image.astype(">f4").view(np.uint8).reshape(3, 16)
    msg.data = array.array("B", rows.tobytes())
    np.testing.assert_array_equal(tm.image_to_array(msg), image)


def _image(**overrides) -> Image:
    msg = tm.array_to_image(np.ones((4, 5), np.float32))
    for key, value in overrides.items():
        setattr(msg, key, value)
    return msg


@pytest.mark.parametrize("overrides,needle", [
    (dict(encoding="yuv422"), "encoding 'yuv422' is not supported"),
    (dict(encoding="rgb8", step=10), r"step 10 is smaller than width\*3 = 15"),
    (dict(step=8), "step 8 is smaller"),
    (dict(height=5), r"expected step\*height"),
    (dict(width=0), "no pixels"),
    (dict(data=array.array("B", b"\x00" * 10)), "has 10 bytes"),
])
def test_malformed_images_are_rejected_with_reason(overrides, needle):
    with pytest.raises(ValueError, match=needle):
        tm.image_to_array(_image(**overrides))


@pytest.mark.parametrize("encoding,array", [
    ("16UC1", np.arange(20, dtype=np.uint16).reshape(4, 5) * 1000),
    ("mono16", np.arange(20, dtype=np.uint16).reshape(4, 5)),
    ("rgb8", np.arange(60, dtype=np.uint8).reshape(4, 5, 3)),
    ("bgr8", np.arange(60, dtype=np.uint8).reshape(4, 5, 3)[::-1]),
])
def test_driver_encodings_round_trip(encoding, array):
    msg = tm.array_to_image(array, encoding)
    assert msg.step == array.shape[1] * array.itemsize * (3 if array.ndim == 3 else 1)
    np.testing.assert_array_equal(tm.image_to_array(msg), array,
                                  err_msg=f"{encoding} did not round-trip")


def test_nan_image_is_rejected_both_ways():
    image = np.zeros((8, 8), np.float32)
    image[3, 4] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        tm.array_to_image(image)
    msg = tm.array_to_image(np.zeros((8, 8), np.float32))
    msg.data = array.array("B", image.tobytes())
    with pytest.raises(ValueError, match="1 non-finite pixel"):
        tm.image_to_array(msg)


def test_image_array_checks():
    with pytest.raises(ValueError, match="mono8 needs 1 channel"):
        tm.array_to_image(np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(ValueError, match=r"\(height, width\) or \(height, width, 3\)"):
        tm.array_to_image(np.zeros((2, 2, 4), np.uint8), "rgb8")
    with pytest.raises(ValueError, match="dtype float64 has no encoding"):
        tm.array_to_image(np.zeros((2, 2)))


# ----------------------------------------------------------------------------------- PointCloud2
@pytest.mark.parametrize("columns", [3, 6, 7])
def test_pointcloud_round_trip_is_exact(columns):
    points = np.random.default_rng(columns).normal(size=(1000, columns)).astype(np.float32)
    msg = tm.array_to_pointcloud2(points)
    assert msg.point_step == 4 * columns and msg.width == 1000 and msg.is_dense
    back = tm.pointcloud2_to_array(msg, tm.pointcloud2_field_names(msg))
    np.testing.assert_array_equal(back, points)


def test_pointcloud_defaults_to_xyz_or_xyz_normals():
    xyz = np.zeros((5, 3), np.float32)
    assert tm.pointcloud2_to_array(tm.array_to_pointcloud2(xyz)).shape == (5, 3)
    assert tm.pointcloud2_to_array(tm.array_to_pointcloud2(np.zeros((5, 7)))).shape == (5, 6)


def test_foreign_pointcloud_layout_with_padding_and_float64_reads():
    """A driver's cloud: float64 x,y,z, an intensity field, 4 bytes padding, row padding."""
    n, height = 4, 2
    dtype = np.dtype({"names": ["x", "y", "z", "intensity"], "formats": ["<f8", "<f8", "<f8", "<f4"],
                      "offsets": [0, 8, 16, 24], "itemsize": 32})
    records = np.zeros(n * height, dtype)
    pts = np.arange(n * height * 3, dtype=np.float64).reshape(-1, 3)
    records["x"], records["y"], records["z"] = pts.T
    rows = np.zeros((height, n * 32 + 8), np.uint8)
    rows[:, : n * 32] = records.view(np.uint8).reshape(height, n * 32)
    msg = PointCloud2(height=height, width=n, point_step=32, row_step=n * 32 + 8, is_bigendian=False)
    msg.fields = [PointField(name=k, offset=o, datatype=d, count=1) for k, o, d in
                  [("x", 0, 8), ("y", 8, 8), ("z", 16, 8), ("intensity", 24, 7)]]
    msg.data = array.array("B", rows.tobytes())
    np.testing.assert_array_equal(tm.pointcloud2_to_array(msg), pts.astype(np.float32))


def _cloud(**overrides) -> PointCloud2:
    msg = tm.array_to_pointcloud2(np.ones((10, 6), np.float32))
    for key, value in overrides.items():
        setattr(msg, key, value)
    return msg


@pytest.mark.parametrize("overrides,needle", [
    (dict(height=2), r"expected row_step"),
    (dict(width=11), "row_step 240 is smaller"),
    (dict(row_step=8), "row_step 8 is smaller"),
    (dict(fields=[PointField(name="x", offset=0, datatype=7, count=1)]), r"lacks field\(s\)"),
    (dict(fields=[PointField(name=k, offset=4 * i, datatype=7, count=2)
                  for i, k in enumerate("xyz")]), "count 2"),
    (dict(fields=[PointField(name=k, offset=4 * i + 16, datatype=7, count=1)
                  for i, k in enumerate("xyz")]), "does not fit"),
    (dict(fields=[PointField(name=k, offset=4 * i, datatype=42, count=1)
                  for i, k in enumerate("xyz")]), "unknown datatype"),
])
def test_malformed_pointclouds_are_rejected_with_reason(overrides, needle):
    with pytest.raises(ValueError, match=needle):
        tm.pointcloud2_to_array(_cloud(**overrides), ("x", "y", "z"))


def test_nan_points_are_rejected():
    points = np.zeros((10, 3), np.float32)
    points[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        tm.array_to_pointcloud2(points)
    msg = tm.array_to_pointcloud2(np.zeros((10, 3), np.float32))
    msg.data = array.array("B", points.tobytes())
    with pytest.raises(ValueError, match="1 point"):
        tm.pointcloud2_to_array(msg)


def test_pointcloud_array_checks():
    with pytest.raises(ValueError, match=r"\(N, C\)"):
        tm.array_to_pointcloud2(np.zeros(3))
    with pytest.raises(ValueError, match="pass field names"):
        tm.array_to_pointcloud2(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="distinct field names"):
        tm.array_to_pointcloud2(np.zeros((3, 3)), ("x", "x", "y"))


# ------------------------------------------------------------------------------------------ Mesh
def test_mesh_round_trip_is_exact():
    rng = np.random.default_rng(1)
    vertices = rng.normal(size=(500, 3))
    faces = rng.integers(0, 500, size=(900, 3))
    v, f = tm.mesh_to_arrays(tm.arrays_to_mesh(vertices, faces))
    np.testing.assert_array_equal(v, vertices)
    np.testing.assert_array_equal(f, faces)


def test_bad_meshes_are_rejected():
    with pytest.raises(ValueError, match="index vertices"):
        tm.arrays_to_mesh(np.zeros((3, 3)), np.array([[0, 1, 3]]))
    with pytest.raises(ValueError, match=r"\(V, 3\)"):
        tm.arrays_to_mesh(np.zeros((3, 2)), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="non-finite"):
        tm.arrays_to_mesh(np.full((3, 3), np.inf), np.array([[0, 1, 2]]))
    empty_v, empty_f = tm.mesh_to_arrays(tm.arrays_to_mesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    assert empty_v.shape == (0, 3) and empty_f.shape == (0, 3)


# ------------------------------------------------------------------------------------------ Pose
def test_pose_round_trip_for_random_transforms():
    rng = np.random.default_rng(2)
    for _ in range(200):
        matrix = np.eye(4)
        matrix[:3, :3] = random_rotation(rng)
        matrix[:3, 3] = rng.normal(size=3)
        pose = tm.matrix_to_pose(matrix)
        q = pose.orientation
        assert abs(np.linalg.norm([q.x, q.y, q.z, q.w]) - 1) < 1e-12
        np.testing.assert_allclose(tm.pose_to_matrix(pose), matrix, atol=1e-12)


def test_pose_of_half_turns_is_stable():
    for axis in np.eye(3):
        matrix = np.eye(4)
        matrix[:3, :3] = 2 * np.outer(axis, axis) - np.eye(3)  # 180 deg about axis
        np.testing.assert_allclose(tm.pose_to_matrix(tm.matrix_to_pose(matrix)), matrix, atol=1e-12)


def test_bad_poses_are_rejected():
    pose = tm.matrix_to_pose(np.eye(4))
    pose.orientation.w = 0.5
    with pytest.raises(ValueError, match="not a unit quaternion"):
        tm.pose_to_matrix(pose)
    pose.orientation.w = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        tm.pose_to_matrix(pose)
    sheared = np.eye(4)
    sheared[0, 1] = 0.1
    with pytest.raises(ValueError, match="orthonormal"):
        tm.matrix_to_pose(sheared)
    mirrored = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="determinant"):
        tm.matrix_to_pose(mirrored)
    projective = np.eye(4)
    projective[3, 0] = 1
    with pytest.raises(ValueError, match="last row"):
        tm.matrix_to_pose(projective)
    with pytest.raises(ValueError, match="4x4"):
        tm.matrix_to_pose(np.eye(3))


# ------------------------------------------------------------------------------------------ fuzz
finite_f32 = st.floats(-1e6, 1e6, width=32)


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float32, st.tuples(st.integers(0, 50), st.sampled_from([3, 6, 7])),
                  elements=finite_f32))
def test_fuzz_pointcloud_round_trip(points):
    np.testing.assert_array_equal(
        tm.pointcloud2_to_array(tm.array_to_pointcloud2(points),
                                tm.POINT_FIELDS_XYZ_NORMAL_SDF[: points.shape[1]]), points)


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float32, st.tuples(st.integers(1, 20), st.integers(1, 20)),
                  elements=finite_f32))
def test_fuzz_image_round_trip(image):
    np.testing.assert_array_equal(tm.image_to_array(tm.array_to_image(image)), image)


@settings(max_examples=150, deadline=None)
@given(height=st.integers(0, 40), width=st.integers(0, 40), step=st.integers(0, 200),
       encoding=st.sampled_from(["32FC1", "mono8", "16UC1", ""]), big=st.booleans(),
       data=st.binary(max_size=2000))
def test_fuzz_garbage_images_raise_only_value_error(height, width, step, encoding, big, data):
    msg = Image(height=height, width=width, step=step, encoding=encoding, is_bigendian=big)
    msg.data = array.array("B", data)
    try:
        out = tm.image_to_array(msg)
    except ValueError:
        return
    assert out.shape == (height, width)


@settings(max_examples=150, deadline=None)
@given(height=st.integers(0, 5), width=st.integers(0, 30), point_step=st.integers(0, 40),
       row_step=st.integers(0, 400), offsets=st.lists(st.integers(0, 40), min_size=3, max_size=3),
       datatype=st.integers(0, 9), data=st.binary(max_size=1200))
def test_fuzz_garbage_clouds_raise_only_value_error(height, width, point_step, row_step, offsets,
                                                    datatype, data):
    msg = PointCloud2(height=height, width=width, point_step=point_step, row_step=row_step)
    msg.fields = [PointField(name=k, offset=o, datatype=datatype, count=1)
                  for k, o in zip("xyz", offsets, strict=True)]
    msg.data = array.array("B", data)
    try:
        out = tm.pointcloud2_to_array(msg)
    except ValueError:
        return
    assert out.shape == (height * width, 3) and np.isfinite(out).all()


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=7, max_size=7))
def test_fuzz_poses_raise_only_value_error(values):
    pose = tm.matrix_to_pose(np.eye(4))
    (pose.position.x, pose.position.y, pose.position.z, pose.orientation.x, pose.orientation.y,
     pose.orientation.z, pose.orientation.w) = values
    try:
        matrix = tm.pose_to_matrix(pose)
    except ValueError:
        return
    np.testing.assert_allclose(matrix[:3, :3].T @ matrix[:3, :3], np.eye(3), atol=1e-9)
