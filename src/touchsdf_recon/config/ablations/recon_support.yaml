# The shipped recon.yaml with the support prior on (keys not named here keep the shipped
# values): one-sided samples of free space below the table plane and above that plane mirrored
# through the known bounding box's centre, so the fit may not put surface under the table or
# above the object's top. Off in recon.yaml since it did not help the procedural prior on the
# real test split (docs/results.md, "Real objects"); this measures it with the shipped prior.
# Valid only for a known placement (the mirror needs the true box centre).
support:
  table: true
  mirrored_top: true
