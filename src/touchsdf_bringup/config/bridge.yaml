# tactile_bridge parameters: a driver's tactile/raw (sensor_msgs/Image) + tactile/pose
# (geometry_msgs/PoseStamped) -> tactile (TactileContact). These defaults fit the simulator's
# driver-style output; README "Using a real sensor" lists what to set for GelSight Mini, DIGIT
# and TacTip. Units: m, s, px.
/**:
  ros__parameters:
    sensor_config: ""           # sensor geometry YAML; empty: touchsdf_common config/tactip.yaml
    crop_px: [0]                # x, y, width, height of the sensor square in the raw image; [0]: centre square
    depth_scale_16uc1_m: 0.001  # m per count of 16UC1/mono16 depth images (millimetres)
    intensity_to_depth_m: 1.9607843e-05  # m per 8-bit intensity step (mono8/rgb8/bgr8): 5 mm / 255
    intensity_offset: 0.0       # intensity of the undeformed skin, subtracted first
    pose_tolerance_s: 0.02      # largest |image stamp - pose stamp|
    pose_wait_s: 0.2            # an image waits this long for a pose that has not arrived yet
    contact_min_area_px: 200    # contact pixels (256 x 256 map) that make a contact
    noise_std_m: -1.0           # per-pixel noise std; < 0: estimated from each image
    emit: peak                  # peak: one touch per contact episode (its largest contact) | every
    episode_timeout_s: 0.5      # peak: an episode also ends after this long without frames
    episode_max_travel_m: 0.01  # peak: ... and at a contact this far from where it began (the arm moved on)
    preprocess: ""              # module:function on each map before contact detection (real-to-sim)
    sensor_offset_xyz_m: [0.0, 0.0, 0.0]    # sensor frame in the tactile/pose frame, m
    sensor_offset_rpy_rad: [0.0, 0.0, 0.0]  # ... and its roll, pitch, yaw, rad
    frame_id: world             # the only tactile/pose frame accepted
    object_id: ""               # empty: the latest ObjectInfo's object_id
