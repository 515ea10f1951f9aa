# The shipped recon.yaml with free-space touch candidates (keys not named here keep the shipped
# values): beside the candidates on the predicted surface, up to 384 points outside it whose SDF
# is within 2 posterior stds of zero (where a part the fit has not found may be). Measured mixed
# (results.md, "Active touch": F@1% better at 20 touches on the procedural objects and at 10 on
# the real ones, CD30k at 10 worse on both), so not shipped.
# docs/results/active_active_*_free_space.csv were measured so:
#   evaluate ... --strategy active --recon-config <this file>
active_touch:
  free_space_candidates: 384
  free_space_z: 2.0
