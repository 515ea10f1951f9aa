# Active touch scored by the surface variance a touch is expected to remove, averaged over the
# whole predicted surface (mm^2; active_touch.py surface_variance_removed), instead of the
# expected information of its patch about the code (nats). The other keys keep the shipped
# values.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_surface_variance.yaml
active_touch:
  objective: surface_variance
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
