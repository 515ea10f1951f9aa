# recon_active_committee.yaml with the committee's term as a tie-break: weight 0.02 (at most
# 4 nats at the clamp, against 0.4-0.8 nats of information for the best candidates).
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_committee_0.02.yaml
active_touch:
  committee_weight: 0.02
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
