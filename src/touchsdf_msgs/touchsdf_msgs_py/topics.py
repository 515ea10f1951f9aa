"""The topic contract in one place: names (relative, under the /touchsdf namespace) and QoS.

Publishers and subscribers import these, so a driver, a node and a recorder can never disagree on
reliability or durability (a transient-local publisher with a volatile subscriber works, the reverse
silently delivers nothing to late joiners).
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

NAMESPACE = "/touchsdf"

TACTILE = "tactile"                  # touchsdf_msgs/TactileContact, sim or driver -> perception
TACTILE_IMAGE = "tactile/image"      # sensor_msgs/Image (32FC1 penetration map), for viewers
OBJECT = "object"                    # touchsdf_msgs/ObjectInfo, sim or operator -> recon
LOCAL_SURFACE = "local_surface"      # touchsdf_msgs/LocalSurface, perception -> recon
RECONSTRUCTION = "reconstruction"    # touchsdf_msgs/Reconstruction, recon -> anyone
MESH_MARKER = "mesh_marker"          # visualization_msgs/Marker TRIANGLE_LIST, recon -> RViz/Foxglove
DIAGNOSTICS = "/diagnostics"         # diagnostic_msgs/DiagnosticArray, every node

TACTILE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
TACTILE_IMAGE_QOS = qos_profile_sensor_data
OBJECT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
LOCAL_SURFACE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                               history=HistoryPolicy.KEEP_ALL)
RECONSTRUCTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
MESH_MARKER_QOS = RECONSTRUCTION_QOS
DIAGNOSTICS_QOS = QoSProfile(depth=10)

#: Every topic of the contract with its message type name and QoS (used by bag_record and tests).
CONTRACT: dict[str, tuple[str, QoSProfile]] = {
    TACTILE: ("touchsdf_msgs/msg/TactileContact", TACTILE_QOS),
    TACTILE_IMAGE: ("sensor_msgs/msg/Image", TACTILE_IMAGE_QOS),
    OBJECT: ("touchsdf_msgs/msg/ObjectInfo", OBJECT_QOS),
    LOCAL_SURFACE: ("touchsdf_msgs/msg/LocalSurface", LOCAL_SURFACE_QOS),
    RECONSTRUCTION: ("touchsdf_msgs/msg/Reconstruction", RECONSTRUCTION_QOS),
    MESH_MARKER: ("visualization_msgs/msg/Marker", MESH_MARKER_QOS),
}
