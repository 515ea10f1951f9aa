# Active touch with the table judged by the sensor's geometry instead of the candidate's height
# (keys not named here keep the shipped values): min_height_m 0.02 refuses every point less
# than 2 cm above the table, which is right for a side touch (the skin's radius reaches below
# the contact) but also refuses a mug's or an open jar's floor (1-2 cm up, pressed from above,
# the sensor well clear of the table); random touches, drawn on the true surface, do press it.
# Here a candidate is kept when the sensor pressing it along its normal (skin and body) stays
# 1 mm above the table, the simulator's own test (touch.table_clearance_m).
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_sensor_height.yaml
active_touch:
  min_height_m: 0.0
  table_clearance_m: 0.001
