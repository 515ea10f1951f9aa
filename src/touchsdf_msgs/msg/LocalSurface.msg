# A local surface patch perceived from one touch, in the world frame.
# Topic: local_surface (reliable, transient local, keep last 1000: touchsdf_msgs_py.topics).
# Published by perception, consumed by reconstruction.

# stamp: copied from the TactileContact; frame_id: frame of points and sensor_pose, normally "world".
std_msgs/Header header

# touch_id and object_id of the TactileContact this patch comes from.
uint32 touch_id
string object_id

# Pose of the sensor frame at the touch, in header.frame_id (metres, unit quaternion).
geometry_msgs/Pose sensor_pose

# Points on (and near) the touched surface, float32 fields, metres, in header.frame_id:
#   x, y, z                      position
#   normal_x, normal_y, normal_z unit outward surface normal (pointing out of the object)
#   sdf                          signed distance of the point to the surface along the normal, metres
#                                (0 for surface points, the sampled offset for samples along normals)
sensor_msgs/PointCloud2 points

# How the patch was made, perception's mode (touchsdf_perception.predictor.MODES): "cnn" (the touch
# CNN), "analytic" (the penetration map back-projected onto the skin) or "flat_disc" (a disc at the
# deepest point, facing the sensor: a baseline).
string method

# Time spent turning the image into the patch, seconds.
float32 inference_time
