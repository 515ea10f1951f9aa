# The object being explored: identity, placement and (in simulation) ground truth.
# Topic: object (reliable, transient local, so late joiners get it).

# stamp: time the object was placed; frame_id: frame of pose, normally "world".
std_msgs/Header header

# Id used in TactileContact.object_id, e.g. "mug:1003", "pybullet:duck", "file:/path/model.obj".
string object_id

# One of bowl, bottle, camera, jar, guitar, mug, or "unknown".
string category

# Placement: world = pose * (scale * normalised), where the normalised object frame is ShapeNetCore v2's
# (+Y up, bounding box centred at the origin with diagonal 1). pose in header.frame_id, metres.
geometry_msgs/Pose pose

# Metres per normalised unit (bounding-box diagonal of the object in metres). Default 0.2.
float64 scale

# Ground-truth mesh in the normalised frame, as a file:// URI; empty when unknown (real world).
string mesh_uri
