# The shipped recon.yaml with the placement search's codes restarted at every rung's end (keys not
# named here keep the shipped values): each hypothesis left after a halving step goes on from the
# training code that best explains the samples at the placement it has reached, not from the
# code it dragged along while its yaw and centre moved (results.md, "Placement from touch":
# the basin, and the three draws measured with it). Not shipped.
#   evaluate ... --placement estimate --recon-config <this file>
placement:
  rematch_rungs: 9         # every rung's end (a search has 5 rungs at 24 starts and 2 survivors)
