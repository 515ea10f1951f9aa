# The shipped recon.yaml with the placement search shipped before the polish (keys not named here
# keep the shipped values): matched codes and the offset grid as shipped, but a search ends with
# the halving's last rung, its survivors not refined further in the same fit.
# docs/results/placement_estimate_2cm20any_no_polish.csv was measured so (docs/results.md,
# "Placement from touch"): evaluate ... --placement estimate --recon-config <this file>
placement:
  polish_iterations: 0
