# Active touch as shipped until session 31: the 6000 proposal points drawn from the decoder's
# whole [-1, 1]^3, where about 150 land on a 0.2 m object's surface and, after the table, the
# 2.5 cm from every touch and the press tests, 2-30 candidates remain of the 768 asked for (the
# shipped [-0.6, 0.6]^3 puts about 5x more on the surface; the shapes lie within +-0.5).
# Goes with src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml (16 targets considered).
# The active ablations made before session 31 (recon_active_{1cm,4cm,uniform,committee*,
# free_space,surface_variance}.yaml) pin the same box.
#   evaluate ... --strategy active --recon-config THIS --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml
active_touch:
  proposal_half_width: 1.0
