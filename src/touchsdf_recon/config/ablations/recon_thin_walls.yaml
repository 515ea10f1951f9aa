# The shipped recon.yaml with a shallower inward offset sample (keys not named here keep the
# shipped values). Each patch point p with normal n also gives the fit p + eps * n with target
# SDF eps; the shipped inward eps, -0.01 (2 mm at the 0.2 m diagonal), lies beyond the wall of
# thin-walled objects (the YCB mug, bowl and cups, the wine glass: walls of 1-2 mm), where the
# true SDF is positive, and teaches the fit walls at least 4 mm thick. -0.0025 (0.5 mm) stays
# inside walls down to 1 mm, but tells the fit little about solid insides (the soup can and the
# water bottle come out hollow in the shipped chain of fits). Measured against the shipped
# offsets in docs/results.md, "Real objects", "Thin walls" (`tools/placement_search_dev.py
# targets` and `fit`, and tools/regenerate_results.sh step `real_test_thin_walls`).
patches:
  offsets: [0.01, -0.0025]  # normalised units: outward 2 mm (free space the sensor was in),
                            # inward 0.5 mm
