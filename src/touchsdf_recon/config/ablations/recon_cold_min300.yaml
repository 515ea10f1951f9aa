# The shipped recon.yaml with every cold start (the mean code: the first fit and each cold
# restart) held for at least 300 iterations before the early stop may end it (keys not named
# here keep the shipped values). The model's recipe (tol 0.002 over 20-iteration windows) stopped
# them at about 100 iterations, far from converged (results.md, "Cold starts that stop too
# early"), so the warm chain won restarts it should have lost. Measured so:
#   evaluate ... --recon-config <this file>
latent_fit:
  min_iterations_cold: 300
