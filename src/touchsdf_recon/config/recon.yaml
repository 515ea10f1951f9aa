# Reconstruction core (recon_node, reconstruct_object): how touches are fitted and meshed.
# Units: the normalised object frame (bounding box centred, diagonal 1, SDF domain [-1, 1]^3);
# world metres / scale = normalised units (scale 0.2 by default: 1 mm = 0.005).
model_dir: ""              # empty: the shipped models/deepsdf_cpu (decoder.pt, latents.pt, card.json)
num_threads: 2             # torch intra-op threads
sensor_config: ""          # sensor geometry YAML ('tactip:' section) for active touch's press
                           # test; empty: touchsdf_common's config/tactip.yaml, as perception

patches:
  offsets: [0.01, -0.01]   # samples p + eps*n (target SDF eps) added per surface point: outward
                           # 2 mm at 0.2 m (free space the sensor came through), inward 2 mm (lies
                           # past walls thinner than 4 mm; 0.5 mm hollows solid objects instead:
                           # ablations/recon_thin_walls.yaml, results.md "Thin walls")
  max_points_per_patch: 500  # surface points kept per touch
  max_outside_fraction: 0.05 # a patch with more points outside the box is rejected (bad pose?)
  box_half_extent: 1.0
  seed: 0

support:                   # free space the placement implies (lower-bound samples of the fit);
                           # off: on the real test split it helped neither the procedural
                           # prior nor the shipped one at 20 touches (results.md, support)
  table: false             # nothing of the object lies below the table plane world z = table_z_m
  table_z_m: 0.0           # the table top in the world frame (m); the simulator's is 0
  mirrored_top: false      # nor above that plane mirrored through the known bbox centre
                           # (true only for a known placement: ObjectInfo's pose = bbox centre)
  samples: 2000            # lower-bound samples in all
  band: 0.2                # slab thickness beyond each plane (normalised units; clamp 0.1)
  seed: 0

sensor_free_space:         # the sensor's body and unpressed skin stood where the object is not:
                           # lower-bound samples from each touch's LocalSurface.sensor_pose, in
                           # the geometry of sensor_config (a driver of another sensor names its
                           # own); on since session 22: known fits 0.46x / 0.93x the CD30k
                           # (procedural / real), and the placement search keeps sizes it lost
  enabled: true
  samples_per_touch: 150   # spread over the body cylinder and the shrunk skin hemisphere
  skin_margin_m: 0.005     # the skin may be pressed in this far (tactip max_penetration_m)
  seed: 0

training_code_starts: 3    # at every cold start (the first fit, and each cold restart) also fit
                           # from the training codes that best explain the samples, in one
                           # batched fit with the mean code; the lowest loss wins (0: off)
cold_restarts: true        # when the touch count has doubled since the last cold start, also fit
                           # from the mean code and keep the lower loss (a warm chain can stay in
                           # a shape mode the touches have left behind); known placement only.
                           # recon_node publishes the warm fit first, the restart after it if it wins
start_selection:           # which of a cold start's fits wins (start_selection.py)
  mode: loss               # loss: the lowest fit loss; holdout: each fit refitted without one
                           # fold of touches and scored on it, the lowest mean held-out loss
  folds: 5                 # holdout: touches dealt round-robin into this many folds
  iterations: 100          # holdout: warm-recipe refit per candidate and fold
  min_touches: 4           # holdout: fewer touches are chosen by fit loss

placement:                 # where the object is (docs/architecture.md, "Placement from touch")
  mode: known              # known: ObjectInfo's pose and scale are the truth (simulation);
                           # estimate: they are a prior (where it stands, about how big) and
                           # the fit estimates position, yaw, size (and tilt) with the shape
  yaw_hypotheses: 8        # estimate: fresh starts with yaws spread over 360 deg ...
  scale_hypotheses: [0.85, 1.0, 1.18]  # ... times these sizes relative to the told one
  yaw_known: false         # the told yaw is right: fresh starts at yaw 0 only
  code_starts: matched     # fresh starts of a yaw begin at the training code that best explains
                           # the samples turned to it, at the told size (mean: the mean code)
  code_points: 128         # samples that score the 166 training codes per yaw (forward only)
  offset_steps: 5          # fresh starts stand on the table at their size, at the best of 5 x 5
  offset_range: 0.1        # offsets along it within +-0.1 (normalised; 2 cm at 0.2 m), scored
                           # like the codes (offset_steps 1: all at the told centre)
  offset_centre: told      # that grid around the told centre, or (touches) around the axis
                           # of the touched walls (a circle fitted to the side-facing patch
                           # points; the told centre where they cover < 120 deg of it)
  estimate_tilt: false     # also fit a tilt (<= max_tilt_deg) about the two horizontal axes
  max_tilt_deg: 20.0
  survivors: 2             # hypotheses kept after a fit, warm starts of the next
  search_iterations: 300   # a search (successive halving of the fresh + warm hypotheses);
                           # one runs when the touch count has doubled since the last
  polish_iterations: 120   # ... then its survivors alone, warm, in the same fit (the halving's
                           # last rung gives them 60); 0: off (results.md measures both)
  rematch_rungs: 0         # at the first N rungs' ends of a search every hypothesis restarts its
                           # code from the training code matched at the placement it reached
                           # (0: off, mixed over three draws: results.md;
                           # ablations/recon_placement_rematch.yaml)
  rematch_compete: false   # ... the restarted copies join the hypotheses beside the originals
                           # and the halving keeps the better (false: they replace them)
  anchor_weight: 0.0       # a search's fresh codes pay this x ||z - z_start||^2 (not the polish):
                           # their shapes cannot bend far to fit a wrong placement (0: off; mixed
                           # over three draws: results.md; ablations/recon_placement_anchor.yaml)
  told_code_starts: 0      # a search also starts the mean code and this many best training codes
                           # at the told placement itself (the known fit's starts), beside the
                           # turned ones: for a told centre and size with the yaw open (0: off;
                           # ablations/recon_placement_yaw_search.yaml)
  refine_iterations: 120   # a fit of the survivors alone
  points_per_hypothesis: 384  # fit samples per hypothesis per iteration
  max_translation: 0.4     # |offset| per axis from the told centre (normalised; 0.1 = 2 cm at 0.2 m)
  max_scale_change: 1.5    # size within [1/1.5, 1.5] x the told size
  on_table: true           # the object stands on the table (support.table_z_m): free space
                           # below it, and its lowest point rests on it
  contact_weight: 1.0
  contact_radius: 0.6      # footprint (normalised units) where the resting point is sought
  contact_samples: 96
  area_exponent: 1.0       # the size principle: rank the halving and the final choice by
  untouched_weight: 0.0    # loss * area^area_exponent * (1 + untouched_weight * share of the
                           # surface > untouched_radius from every touch); area: the convex hull
                           # of the probes inside (results.md; 0 and 0: by the loss alone)
  untouched_radius: 0.15   # told normalised units (0.15 = 3 cm at 0.2 m)
  untouched_probes: 4096   # random points of each hypothesis's box that find its surface
  untouched_shell: 0.02    # ... those with |SDF| < this (normalised units)
  seed: 0

active_touch:              # where to touch next (active_touch.py, docs/architecture.md "Active
                           # touch"); normalised units unless _m (metres)
  candidates: 768          # surface points scored per decision
  proposal_points: 6000    # random box points projected onto the predicted surface ...
  proposal_half_width: 0.6 # ... drawn from [-w, w]^3 (the shapes lie within +-0.5; 1.0, the
                           # decoder's whole box, before session 31: about 5x fewer on the surface)
  projection_steps: 3      # ... by this many Newton steps on the SDF
  near_surface: 0.1        # proposals with |sdf| above this are dropped before projecting
  on_surface: 0.01         # ... and after projecting
  data_points: 768         # touched surface points in the Laplace posterior of the code
  noise_std_m: 0.001       # std of one observed SDF value (about the patch error)
  prior_shrinkage: 0.05    # training-code covariance shrunk towards its mean variance
  patch_radius_m: 0.006    # a touch observes the surface this far around its centre
  patch_points: 8          # patch points in the information estimate (centre + ring)
  max_patch_deviation_m: 0.002  # predicted surface farther from the patch disc: an edge, skip
  suggestion_spacing_m: 0.015   # suggestions at least this far apart
  approach_samples: 8      # the press must fit the predicted shape: the sensor centre, from
  approach_clearance: 0.8  # contact to the body's end (sensor_config), keeps approach_clearance
                           # x the skin radius from the surface (8 samples; the SDF saturates at
                           # the fit's clamp), and points 1 mm under the patch disc are inside
  min_separation_m: 0.025  # from every touched point (1 cm before session 23: touches kept
                           # apart see more of the shape; results.md, "Active touch")
  min_height_m: 0.02       # above the table (lower side touches put the sensor into it; a
                           # cup's floor, 1-2 cm up, is refused with them)
  table_clearance_m: null  # the sensor pressing the candidate along its normal (sensor_config's
                           # skin and body) keeps its lowest point this far above the table (m;
                           # the geometry min_height_m stands in for: a cup's floor is pressed
                           # from above); null: not checked
  min_normal_z: -0.2       # outward normal's world z at least this (no touch from below)
  top_normal_z: null       # normal's world z at least this: pressed from above, not held-up
                           # tested (a lid the fit lowers or rounds is found all the same; null:
                           # every candidate is tested)
  top_radius_m: null       # ... only this close to the placement's vertical axis (null: anywhere)
  free_space_candidates: 0 # also this many candidates in free space where the surface may be
  free_space_z: 2.0        # (its SDF within 2 posterior stds of zero: a handle not found yet);
                           # the press aims there and goes on to the predicted surface (0: off)
  committee_weight: 0.0    # the cold start's other fits as a committee: a candidate where their
                           # surfaces lie far from the current one tells the basins apart; its
                           # log-likelihood ratio (nats, mean over members) x this joins the score
                           # (0: off; results.md "Active touch", a committee of the other fits)
  committee_loss_ratio: 2.0  # members with a loss on the current samples above this x the
                           # current fit's are left out
  committee_points: 4096   # samples that score those losses (forward passes only)
  objective: information   # what a touch is worth: information, the expected information of its
                           # patch about the code (nats), or surface_variance, the surface
                           # variance it is expected to remove, averaged over the predicted
                           # surface (mm^2; a code direction counts by how much surface it moves),
                           # or uniform, the same candidates in a random order (a control)
  variance_points: 1024    # surface samples that average (surface_variance)
  seed: 0

latent_fit: {}             # overrides of the model's own fit recipe (card.json "latent_fit",
                           # from config/deepsdf_cpu.yaml), e.g. {max_iterations: 1000, lr: 5.0e-4}
                           # for the paper's fixed recipe

live_meshing:              # meshes published after every fit
  resolution: 128
  coarse_resolution: 16
  mode: coarse_to_fine
  bf16: auto               # bfloat16 where the CPU has bf16 matrix units (AMX, AVX512-BF16), else
                           # float32, 1.8-3.6x faster there (precision.py)

final_meshing:             # the `reconstruct` service and reconstruct_object
  resolution: 256
  coarse_resolution: 32
  mode: coarse_to_fine
  bf16: auto
  keep_largest_component: true  # drop floating blobs where no sample constrains the SDF (every
                                # category is one part; live meshes keep them, as fitted) ...
  attached_gap: 0.01            # ... but not pieces this close to the largest (normalised units,
                                # 2 mm at 0.2 m): a handle marching cubes cut off at its neck
