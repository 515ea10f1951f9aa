"""numpy conversions for the messages the touchsdf graph exchanges.

In the spirit of sensor_msgs_py (which ships in no PyPI wheel): each function checks its input and
raises ValueError saying what is wrong, and none loops over points in Python.
"""

from touchsdf_msgs_py.conversions import (
    POINT_FIELDS_XYZ,
    POINT_FIELDS_XYZ_NORMAL,
    POINT_FIELDS_XYZ_NORMAL_SDF,
    array_to_image,
    array_to_pointcloud2,
    arrays_to_mesh,
    image_to_array,
    matrix_to_pose,
    mesh_to_arrays,
    pointcloud2_field_names,
    pointcloud2_to_array,
    pose_to_matrix,
)

__all__ = [
    "POINT_FIELDS_XYZ",
    "POINT_FIELDS_XYZ_NORMAL",
    "POINT_FIELDS_XYZ_NORMAL_SDF",
    "array_to_image",
    "array_to_pointcloud2",
    "arrays_to_mesh",
    "image_to_array",
    "matrix_to_pose",
    "mesh_to_arrays",
    "pointcloud2_field_names",
    "pointcloud2_to_array",
    "pose_to_matrix",
]
