# The shipped recon.yaml with the placement search's polish on (keys not named here keep the
# shipped values): after a search its 2 survivors are refined 120 iterations more in the same
# fit. Measured better for one cold fit over three draws, worse in the live graph (results.md,
# "Placement from touch"), so not shipped.
# docs/results/placement_estimate_2cm20any_polish.csv was measured so:
#   evaluate ... --placement estimate --recon-config <this file>
placement:
  polish_iterations: 120
