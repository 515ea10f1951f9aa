# The shipped recon.yaml with active-touch candidates kept 1 cm from every touched point, as
# shipped until session 23 (2.5 cm since; keys not named here keep the shipped values): worse
# in CD30k at every touch count on both object sets (results.md, "Active touch").
# docs/results/active_active_*_1cm.csv were measured so:
#   evaluate ... --strategy active --fit-every-touch --recon-config <this file>
active_touch:
  min_separation_m: 0.01
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
