# Where recon believes the object is, and how sure it is (recon_node with placement: estimate;
# with placement: known it repeats ObjectInfo's placement once per fit).
# Topic: placement (reliable, transient local).

# stamp: time of the fit; frame_id: frame of pose, normally "world".
std_msgs/Header header

string object_id

# known: the placement is ObjectInfo's, taken as the truth; estimate: fitted with the shape.
string mode

uint32 num_touches

# The placement in use: world = pose * (scale * normalised), as ObjectInfo; the published
# Reconstruction mesh is placed with it.
geometry_msgs/Pose pose
float64 scale                 # metres per normalised unit (bounding-box diagonal, m)

# What recon was told (ObjectInfo), for comparison.
geometry_msgs/Pose told_pose
float64 told_scale

# How sure: the surviving hypotheses of the fit, best first (yaw about the table normal relative
# to the told pose, deg; size relative to the told one; final fit loss; "best" ranks by the fit
# loss times the hypothesis's hull area^placement.area_exponent, the size principle, so with it
# on the losses need not rise along the list), and the largest yaw
# difference from the best among those whose loss is within 1.5x of it (0: one clear winner;
# large for objects that look the same turned, such as bowls).
float32[] hypothesis_yaw_deg
float32[] hypothesis_scale
float32[] hypothesis_loss
float32 yaw_spread_deg
