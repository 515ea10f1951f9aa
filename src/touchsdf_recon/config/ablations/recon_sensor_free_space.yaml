# The shipped recon.yaml with the free space each touch's sensor stood in as lower-bound fit
# samples (keys not named here keep the shipped values): the body cylinder and the skin
# hemisphere shrunk by the deepest reportable press, from LocalSurface.sensor_pose
# (sensor_free_space.py; results.md, "Placement from touch": free space where each sensor
# stood). Offline, seed 0, float32: known placement mean CD30k 0.46x / 0.93x of the same fit
# without it (procedural / real); estimate 9.1x / 1.65x of the known fit, against the shipped
# 2.83x / 3.32x (guitar:1001 ends 46 mm off). Not shipped.
#   evaluate ... --recon-config <this file>
sensor_free_space:
  enabled: true
