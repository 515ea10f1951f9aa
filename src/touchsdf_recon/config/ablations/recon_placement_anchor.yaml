# The shipped recon.yaml with the placement search's fresh codes anchored to the training codes
# they started from (keys not named here keep the shipped values): each fresh hypothesis pays
# anchor_weight * ||z - z_start||^2 during the search (not the polish, not warm starts), so its
# shape cannot bend far to fit a wrong placement. Unanchored, the codes move ||z - z_start||^2
# 1.3-2.2 in a search (guitar:1001, seed 0), about the squared distance between two training
# codes (1.9). Measured over three draws and not shipped (results.md, "Placement from touch").
#   evaluate ... --placement estimate --recon-config <this file>
placement:
  anchor_weight: 1.0e-3    # guitar:1001: the drift 0.67-0.87 instead of 1.3-2.2
