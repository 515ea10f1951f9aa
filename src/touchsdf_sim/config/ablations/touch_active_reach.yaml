# The shipped touch.yaml with 64 suggested targets considered per touch instead of 16, those the
# arm model refuses (below the table, out of IK reach: no motion) not counted as tries; at most
# 16 are still pressed (keys not named here keep the shipped values). Measured beside the shipped
# rule in docs/results.md, "Active touch": with 16, most decisions ended in a random touch,
# because recon's best targets lie where the arm cannot go (which is why no touch went there).
#   evaluate --strategy active --touch-config THIS --recon-config src/touchsdf_recon/config/ablations/recon_active_pool.yaml
touch:
  guided_max_candidates: 64
