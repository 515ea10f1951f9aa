# Simulated workspace and touch procedure (TouchSDF appendix C.1). Units: metres, radians.
scene:
  object_position_m: [0.40, 0.0]  # (x, y) of the object's bbox centre on the table (z = 0)
  object_scale: 0.2               # world = object_pose * (scale * normalised); paper: 20 %
  object_yaw_rad: 0.0             # rotation of the placed object about world z
  object_up_axis: y               # up axis of the input mesh: y (normalised/ShapeNet) or z
  ray_threads: 1                  # rayTestBatch numThreads (0: Bullet decides, 1: one core)
  use_arm: true                   # false: floating sensor (no IK), e.g. whole-surface datasets
  arm:
    urdf: xarm/xarm6_robot.urdf   # relative to pybullet_data, or absolute
    flange_link: link6            # tool flange link (xarm6: link6; kuka_iiwa: lbr_iiwa_link_7)
    flange_offset_m: 0.0          # flange frame -> TacTip mount face (kuka_iiwa link 7: 0.045)
    mount_roll_rad: 0.0           # sensor x axis = flange x rotated about flange z by this
    base_position_m: [0.0, 0.0, 0.0]  # arm base in world (kuka_iiwa reaches better at x=-0.2)
    base_yaw_rad: 0.0
    # IK seed and rest configuration: sensor pointing down 0.25 m above the object (xarm6)
    home_joints_rad: [0.0, -0.18, -0.76, 0.0, 0.94, 0.0]
    ik_iterations: 5              # IK calls, each restarted from the reached configuration
    ik_solver_iterations: 100     # maxNumIterations of one PyBullet IK call
    ik_residual_m: 1.0e-5         # residualThreshold of one PyBullet IK call
    use_null_space: false         # PyBullet's null-space IK pulls to the rest pose: 6 % vs 86 %
    reach_tolerance_m: 0.001      # reachable: achieved sensor origin within 1 mm ...
    reach_tolerance_rad: 0.0087266  # ... and orientation within 0.5 deg of the command
touch:
  sampling: accessible            # accessible (arm IK, from above the table) | whole_surface
  step_m: 0.0005                  # inward press step
  start_clearance_m: 0.002        # skin tip above the target when the approach starts
  max_press_m: 0.006              # deepest travel past the target before "no contact"
  roll: random                    # roll about the sensor axis: random (uniform) | fixed
  roll_rad: 0.0                   # roll used when roll: fixed
  max_target_tries: 50            # accessible sampling: candidate targets before giving up
  table_clearance_m: 0.001        # accessible: lowest sensor point at least this above z = 0
  reject_body_collision: true     # skip touches whose sensor body would enter the object
  # guided touches (targets suggested from the shape estimate, strategy active): the approach
  # starts guided_approach_m out along the normal and stops at the first contact, so a surface
  # in front of the estimate is met on the way in; the press may go about 3 surface std past
  # the target, within [guided_min_search_m, guided_max_search_m]
  guided_approach_m: 0.04
  guided_min_search_m: 0.01
  guided_max_search_m: 0.04
  guided_max_tries: 16            # suggested targets pressed per touch before a random one
  guided_max_candidates: 64       # suggested targets considered per touch: those the arm model
                                  # refuses (below the table, out of IK reach; no motion) do not
                                  # count as tries (16 before session 31: most decisions fell
                                  # back to a random touch; results.md "Active touch")
  active_random_every: 3          # strategy active: every Nth touch random all the same (0: never):
                                  # suggestions lie on the fitted shape, a part it lacks is found by chance
                                  # (0 measured in session 26: worse on procedural objects; results.md)
