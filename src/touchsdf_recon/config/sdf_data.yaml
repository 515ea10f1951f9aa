# SDF training data of the procedural-only `cpu` prior shipped before (models/deepsdf_cpu_procedural;
# the shipped prior uses sdf_data_real.yaml): make_sdf_dataset --objects <this file>
# Object split (project-wide): procedural instances 0..499 train, 500..999 validation,
# 1000 and above are UNSEEN test objects, never used in any training. This file lists
# training objects only: 6 categories x instances 0..24 (stop is exclusive).
# Command: make_sdf_dataset --objects src/touchsdf_recon/config/sdf_data.yaml --output data/sdf --workers 2

seed: 0                    # per-object RNG = f(seed, spec), independent of order and workers

objects:
  categories: [bowl, bottle, camera, jar, guitar, mug]
  instances: [0, 25]       # [start, stop): instances 0..24 (training split)
  specs: []                # extra explicit specs, e.g. ["mug:30"] or a mesh path

sampling:                  # per object, normalised frame (bbox centred, diagonal 1)
  num_uniform: 5000        # uniform in [-1, 1]^3
  num_near_surface: 20000  # surface samples + Gaussian noise
  num_tight_box: 10000     # uniform in the bbox padded by tight_box_margin
  # DeepSDF's noise variances 0.0025 / 0.00025 (std 0.05 / 0.0158) are for unit-sphere
  # shapes; our frame is half that size (radius <= 0.5), so the stds halve. Half the
  # near-surface samples get each std.
  near_surface_stds: [0.025, 0.0079]
  tight_box_margin: 0.05   # bbox padding on every side
  uniform_half_extent: 1.0 # SDF domain [-1, 1]^3
  max_faces: 10000         # mesh simplification limit passed to load_object
