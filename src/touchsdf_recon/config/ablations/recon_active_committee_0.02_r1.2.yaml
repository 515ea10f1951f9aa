# recon_active_committee_0.02.yaml with only the members that explain the touches almost as
# well as the fit (loss <= 1.2x the fit's, not 2x): fewer stale members.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_committee_0.02_r1.2.yaml
active_touch:
  committee_weight: 0.02
  committee_loss_ratio: 1.2
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
