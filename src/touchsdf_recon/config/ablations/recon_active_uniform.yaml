# A control for active touch: the same candidates (on the predicted surface, reachable, held up,
# 2.5 cm from every touch, the suggestions 1.5 cm apart) in a random order instead of ranked by
# their expected information (active_touch.objective "uniform"). It tells what the scoring adds
# over a blind choice on the estimate; --strategy random instead samples the true surface, which
# only a simulator knows. The other keys keep the shipped values.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_uniform.yaml
active_touch:
  objective: uniform
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
