# DeepSDF experiment spec: the procedural-only `cpu` prior, shipped until the real-object prior
# (config/deepsdf_cpu.yaml) replaced it. Trains in under 60 minutes on 2 shared CPU cores on 6
# categories x 25 procedural training objects (data/sdf, see sdf_data.yaml).
# Train:  train_deepsdf --experiment runs/deepsdf_cpu_procedural --spec src/touchsdf_recon/config/ablations/deepsdf_cpu_procedural.yaml
# Units: the normalised object frame (bounding box centred, diagonal 1, SDF domain [-1, 1]^3).
# Differences from deepsdf_paper.yaml, and why:
#  * width 256 instead of 512: 4x fewer FLOPs per point (measured 8x256 bf16 train step ~0.1 s
#    per 16k points vs ~0.4 s for 8x512) and 3-4x faster test-time fits and meshing;
#    150 training shapes do not need the paper's capacity. Input, encoding, depth, skip and
#    latent size stay as in Table 2 (the skip layer's predecessor is 256 - 188 = 68 wide).
#  * bf16 autocast (AMX on this CPU): ~2.5x faster training steps; the loss, the positional
#    encoding and the optimiser state stay float32.
#  * 6144 samples per object per epoch (of 35000) and batches of 8192 points: the same 150
#    epochs at ~1/6 of the paper's point count, fitting the time budget (~20 s per epoch with 1
#    thread while other jobs share the cores).
#  * network lr 5e-4 instead of 1e-5: DeepSDF's own value. With ~17k optimiser steps (vs the
#    paper's GPU schedule over all points) 1e-5 would move each weight by at most ~0.17 in
#    total, far too little to learn 150 shapes; 5e-4 trains without the clamp dying
#    (predictions beyond +-0.1 get no gradient, so far larger rates are risky).

data:
  dir: data/sdf            # folder written by make_sdf_dataset (sdf_data.yaml: 150 objects)
  objects: []              # [] = all objects of the dataset

decoder:
  latent_size: 128         # latent code z (Table 2)
  hidden_width: 256        # Table 2: 512
  num_layers: 8            # hidden FC layers, ReLU
  skip_layers: [4]         # layer 4 (0-based) sees [h (68), latent (128), gamma(x) (60)] = 256
  positional_encoding: true
  num_frequencies: 10      # gamma(x): sin/cos(2^(i-1) pi x), i = 1..10, per coordinate
  include_xyz: false       # input 188 = 128 + 60 as in Table 2
  weight_norm: true        # costs < 5% here
  dropout: 0.0
  output_tanh: true

training:
  epochs: 150
  batch_points: 8192       # points per optimiser step
  samples_per_shape: 6144  # drawn per object per epoch, half inside / half outside
  balance_signs: true
  lr_network: 5.0e-4       # Adam, decoder (see header)
  lr_latent: 1.0e-3        # Adam, latent codes (as the paper)
  lr_factor: 0.9           # ReduceLROnPlateau on the epoch loss
  lr_patience: 10          # epochs
  clamp: 0.1               # clamped L1 delta (prediction and target)
  latent_init_std: 0.01    # latent codes ~ N(0, 0.01^2)
  code_reg_lambda: 1.0e-4  # ||z||^2 prior weight
  code_reg_warmup_epochs: 100
  bf16: true
  checkpoint_every: 5      # epochs
  num_threads: 2           # the budget; `train_deepsdf --threads 1` is faster when the 2 cores
                           # are shared with other jobs (OpenMP barriers stall)
  seed: 0

latent_fit:                # CPU recipe of the test-time fit (tuned with benchmarks/bench_latent_fit.py)
  lr: 1.0e-2               # 20x the paper's 5e-4: same CD on unseen objects in ~150-500
                           # iterations instead of 1000 (cold start from the mean latent)
  max_iterations: 1000     # cold start (the paper's cap)
  max_iterations_warm: 100 # warm start from the previous fit (one more touch)
  lr_warm: 2.0e-3          # smaller steps near the optimum (1e-2 bounces around it)
  clamp: 0.1
  reg_weight: 1.0e-4
  init: mean               # mean training latent
  init_std: 0.01
  scheduler: plateau       # ReduceLROnPlateau on the windowed loss
  lr_factor: 0.5
  lr_patience: 2           # windows
  points_per_iteration: 2048  # random subset per iteration (the final loss uses all points)
  bf16: true
  window: 20               # iterations per loss window
  tol: 2.0e-3              # stop when the windowed loss falls by < 0.2% per window
  min_iterations: 40
  seed: 0

meshing:
  resolution: 256          # cells per axis over [box_min, box_max]^3
  coarse_resolution: 32
  box_min: -1.0
  box_max: 1.0
  margin: 1.5
  mode: coarse_to_fine
  batch_points: 16384
  bf16: true
  keep_largest_component: false
