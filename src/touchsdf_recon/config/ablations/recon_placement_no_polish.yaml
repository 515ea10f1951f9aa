# The shipped recon.yaml without the placement search's polish (keys not named here keep the
# shipped values): the survivors of a search are not refined after it, as shipped until session
# 11. Over three draws worse by every measure (results.md, "Placement from touch").
# docs/results/placement_estimate_2cm20any_no_polish.csv was measured so:
#   evaluate ... --placement estimate --recon-config <this file>
placement:
  polish_iterations: 0
