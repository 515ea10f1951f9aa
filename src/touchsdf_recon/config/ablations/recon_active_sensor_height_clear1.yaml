# The sensor-clearance rule (recon_active_sensor_height.yaml) with the body's axis held a whole
# sensor radius from the predicted surface (approach_clearance 1.0; shipped 0.8, which lets the
# body overlap a wall by 0.2 R): a jar's floor is then pressed only where the 40 mm sensor fits
# inside the cavity (session 33: jar:1000's floor presses 0.12-0.17 from the axis of a 0.20
# floor met its inner wall). Keys not named here keep the shipped values.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_sensor_height_clear1.yaml
active_touch:
  min_height_m: 0.0
  table_clearance_m: 0.001
  approach_clearance: 1.0
