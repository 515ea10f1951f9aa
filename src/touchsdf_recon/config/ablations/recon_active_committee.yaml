# Active touch with the committee of the cold start's other fits (active_touch.py
# committee_information; the other keys keep the shipped values): a candidate's score gains the
# mean log-likelihood ratio (nats) of a surface observation there, current fit against each
# member that still explains the touches (loss <= 2x the current fit's).
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_committee.yaml
active_touch:
  committee_weight: 1.0
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
