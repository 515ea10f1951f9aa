# The shipped recon.yaml with active-touch candidates kept 4 cm (not 2.5 cm) from every touched
# point (keys not named here keep the shipped values). Measured mixed (results.md, "Active
# touch": better on the procedural objects at 10-20 touches, worse on the real test meshes),
# so not shipped. docs/results/active_active_*_4cm.csv were measured so:
#   evaluate ... --strategy active --fit-every-touch --recon-config <this file>
active_touch:
  min_separation_m: 0.04
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
