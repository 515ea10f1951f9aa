# Active touch scored by the surface variance a touch is expected to remove, averaged over the
# whole predicted surface (mm^2; active_touch.py surface_variance_removed), instead of the
# expected information of its patch about the code (nats). The other keys keep the shipped
# values.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_surface_variance.yaml
active_touch:
  objective: surface_variance
