# recon_active_top.yaml with the exemption from the held-up test only for up-facing candidates
# within 1 cm of the placement's vertical axis: a lid lies about the axis, while a fitted top
# too wide or too high put exempt candidates over nothing (jar:1001: 75 presses found no
# contact; results.md, "Active touch", session 31). The other keys keep the shipped values.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_top_centre.yaml
active_touch:
  top_normal_z: 0.9
  top_radius_m: 0.01
