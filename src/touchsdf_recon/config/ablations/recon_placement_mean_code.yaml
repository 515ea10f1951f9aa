# The shipped recon.yaml with the placement estimate shipped before (keys not named here keep
# the shipped values): every fresh hypothesis of a search starts from the mean training code at
# the told centre (no code matching, no offset grid, not moved to stand on the table at its size),
# and the survivors are not polished after the search.
# docs/results/placement_estimate_2cm20any_mean_code.csv was measured so (docs/results.md,
# "Placement from touch"): evaluate ... --placement estimate --recon-config <this file>
placement:
  code_starts: mean
  offset_steps: 1
  polish_iterations: 0
