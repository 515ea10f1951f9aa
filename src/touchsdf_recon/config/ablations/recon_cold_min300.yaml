# The shipped recon.yaml with every cold start (the mean code: the first fit and each cold
# restart) held for at least 300 iterations before the early stop may end it (keys not named
# here keep the shipped values). The model's recipe (tol 0.002 over 20-iteration windows) stops
# them at about 100 iterations, far from converged. Measured in session 24 and not shipped: the
# converged starts win more restarts, better on some objects and worse on others, no mean
# better in both metrics (results.md, "Cold starts that stop too early"). Measured so:
#   evaluate ... --recon-config <this file>
latent_fit:
  min_iterations_cold: 300
