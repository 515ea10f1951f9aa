# Active touch with candidates pressed from above (outward normal's world z >= 0.9) exempt from
# the held-up test (keys not named here keep the shipped values): on a jar the fit of a few
# touches lowers and rounds the lid, so the test refused 28-40 of the 30-42 up-facing candidates
# that left the sensor clear (results.md, "Active touch", session 31), while the guided approach
# (4 cm out, stopping at the first contact) would find the true lid wherever it is.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_top.yaml
active_touch:
  top_normal_z: 0.9
