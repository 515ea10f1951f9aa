# The shipped recon.yaml with free-space touch candidates (keys not named here keep the shipped
# values): beside the candidates on the predicted surface, up to 384 points outside it whose SDF
# is within 2 posterior stds of zero (where a part the fit has not found may be). Measured mixed
# on three seeds (results.md, "Active touch", session 28: F@1% better at 20 touches on the
# procedural objects, worse at 5-10 there and at 10-20 on the real ones), so not shipped.
# docs/results/active_active_*_free_space.csv were measured so:
#   evaluate ... --strategy active --recon-config <this file>
active_touch:
  free_space_candidates: 384
  free_space_z: 2.0
  # its rows were made before session 31, with the proposals from the decoder's whole box and
  # 16 targets considered per touch (recon_active_small_pool.yaml; evaluate with
  # --touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml)
  proposal_half_width: 1.0
