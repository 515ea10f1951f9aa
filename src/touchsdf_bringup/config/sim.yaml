# sim_node parameters of the live session (bringup, launch/live.launch.yaml). Units: m, rad, Hz.
/**:
  ros__parameters:
    object: "mug:1003"        # unseen procedural mug (instances >= 1000 are never trained on)
    scale: 0.2                # metres per normalised unit (the paper scales ShapeNet to 20 %)
    object_x: 0.40            # bbox centre on the table, m
    object_y: 0.0
    object_yaw: 0.0           # rad about world z
    arm: xarm6                # xarm6 | kuka_iiwa | none (floating sensor, whole surface)
    accessible_only: true     # reachable by IK from above the table (paper's robot setting)
    seed: 0
    num_touches: 20
    rate_hz: 2.0
    strategy: random          # random | active (touch where recon's shape is least certain)
    suggest_timeout_s: 20.0   # active: wait this long for recon's suggestion, then touch at random
                              # (a fit takes 15-50 s on a CPU without bf16 units: raise it there)
    max_attempts_per_touch: 10
    wait_for_subscribers: 1   # bringup sets 2 when it records
    frame_id: world
    publish_image: true
    output: contact           # contact (TactileContact on tactile) | driver (Image + PoseStamped)
    driver_encoding: 32FC1    # output driver: 32FC1 (metres) | mono8 (255 = 5 mm)
    driver_frames: 3          # output driver: frames per touch while pressed, then one released
    driver_rate_hz: 30.0      # output driver: stream frame rate (stamps)
    image_noise_m: 0.0        # m, per-pixel noise std of the published maps (0: clean)
