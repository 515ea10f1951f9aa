# The shipped recon.yaml with the inward offset shipped until session 17 (keys not named here
# keep the shipped values). Each patch point p with normal n also gives the fit p + eps * n with
# target SDF eps; this inward eps, -0.01 (2 mm at the 0.2 m diagonal), lies beyond the wall of
# thin-walled objects (the YCB mug, bowl and cups, the wine glass: walls of 1-2 mm), where the
# true SDF is positive, and teaches the fit walls at least 4 mm thick. The shipped -0.0025
# (0.5 mm) stays inside walls down to 1 mm. Measured against each other in docs/results.md,
# "Real objects", "Thin walls" (`tools/placement_search_dev.py targets` and `fit`).
patches:
  offsets: [0.01, -0.01]  # normalised units: outward 2 mm (free space the sensor was in),
                          # inward 2 mm
