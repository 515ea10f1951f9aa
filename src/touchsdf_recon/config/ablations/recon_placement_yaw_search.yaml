# The shipped recon.yaml with the placement estimated where only the yaw is open: the object
# stands where it was told and is as large as told (a fixture, a marked spot, a measured box),
# its yaw unknown (keys not named here keep the shipped values). 8 turned starts, each from the
# training code that best explains the touches at its yaw, plus the known placement's own
# starts (the mean code and 3 training codes at yaw 0); centre and size may move 1 mm / 2 %.
# Told the true placement, this fits the real test meshes to 0.6-0.7x the known fit's CD30k
# at a level or lower F@1% (results.md, "Placement from touch": a yaw search at the told
# placement). Not shipped.
#   evaluate ... --placement estimate --recon-config <this file>
placement:
  mode: estimate
  scale_hypotheses: [1.0]  # the told size only ...
  max_scale_change: 1.02   # ... within 2 %
  offset_steps: 1          # no offset grid: the told centre ...
  offset_range: 0.0
  max_translation: 0.005   # ... within 0.005 (1 mm at 0.2 m)
  told_code_starts: 3      # the known fit's starts (mean code + 3 training codes) at yaw 0
