# Active touch from a pool of candidates about 5x larger: the 6000 proposal points drawn from
# [-0.6, 0.6]^3, where the decoder's shapes lie (diagonal 1: within +-0.5), instead of the
# decoder's whole [-1, 1]^3, where about 150 land on a 0.2 m object's surface and, after the
# table, the 2.5 cm from every touch and the press tests, 2-30 remain of the 768 asked for.
# Goes with src/touchsdf_sim/config/ablations/touch_active_reach.yaml (64 targets considered).
#   evaluate ... --strategy active --recon-config THIS --touch-config src/touchsdf_sim/config/ablations/touch_active_reach.yaml
active_touch:
  proposal_half_width: 0.6
