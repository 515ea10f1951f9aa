# The shipped touch.yaml with 16 suggested targets considered per touch instead of 64, as shipped
# until session 31 (keys not named here keep the shipped values). With 16, most decisions ended
# in a random touch: recon's best targets lie where the arm cannot go (which is why no touch went
# there), and the arm model refused them (docs/results.md, "Active touch", session 30).
#   evaluate --strategy active --touch-config THIS --recon-config src/touchsdf_recon/config/ablations/recon_active_small_pool.yaml
touch:
  guided_max_candidates: 16
