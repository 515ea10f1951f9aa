# DeepSDF experiment spec: the shipped `cpu` prior (models/deepsdf_cpu). The 150 procedural training
# objects (6 categories x 25) and the 16 real train-split meshes (config/real_objects.yaml), in
# each category's canonical frame; the same decoder and recipe as the procedural-only prior
# (ablations/deepsdf_cpu_procedural.yaml, which says why each differs from deepsdf_paper.yaml),
# but 5120 samples per object per epoch so 166 objects train within 60 minutes on 2 cores.
# Data:   make_sdf_dataset --objects src/touchsdf_recon/config/sdf_data_real.yaml --output data/sdf_real --workers 2
# Train:  train_deepsdf --experiment runs/deepsdf_cpu --spec src/touchsdf_recon/config/deepsdf_cpu.yaml --threads 1
#         (1911 s with 1 thread; docs/results.md, "Real objects")
# Units: the normalised object frame (bounding box centred, diagonal 1, SDF domain [-1, 1]^3).

data:
  dir: data/sdf_real       # folder written by make_sdf_dataset (sdf_data_real.yaml)
  objects: ["bowl:0", "bowl:1", "bowl:2", "bowl:3", "bowl:4", "bowl:5", "bowl:6", "bowl:7",
            "bowl:8", "bowl:9", "bowl:10", "bowl:11", "bowl:12", "bowl:13", "bowl:14", "bowl:15",
            "bowl:16", "bowl:17", "bowl:18", "bowl:19", "bowl:20", "bowl:21", "bowl:22",
            "bowl:23", "bowl:24", "bottle:0", "bottle:1", "bottle:2", "bottle:3", "bottle:4",
            "bottle:5", "bottle:6", "bottle:7", "bottle:8", "bottle:9", "bottle:10", "bottle:11",
            "bottle:12", "bottle:13", "bottle:14", "bottle:15", "bottle:16", "bottle:17",
            "bottle:18", "bottle:19", "bottle:20", "bottle:21", "bottle:22", "bottle:23",
            "bottle:24", "camera:0", "camera:1", "camera:2", "camera:3", "camera:4", "camera:5",
            "camera:6", "camera:7", "camera:8", "camera:9", "camera:10", "camera:11",
            "camera:12", "camera:13", "camera:14", "camera:15", "camera:16", "camera:17",
            "camera:18", "camera:19", "camera:20", "camera:21", "camera:22", "camera:23",
            "camera:24", "jar:0", "jar:1", "jar:2", "jar:3", "jar:4", "jar:5", "jar:6", "jar:7",
            "jar:8", "jar:9", "jar:10", "jar:11", "jar:12", "jar:13", "jar:14", "jar:15",
            "jar:16", "jar:17", "jar:18", "jar:19", "jar:20", "jar:21", "jar:22", "jar:23",
            "jar:24", "guitar:0", "guitar:1", "guitar:2", "guitar:3", "guitar:4", "guitar:5",
            "guitar:6", "guitar:7", "guitar:8", "guitar:9", "guitar:10", "guitar:11",
            "guitar:12", "guitar:13", "guitar:14", "guitar:15", "guitar:16", "guitar:17",
            "guitar:18", "guitar:19", "guitar:20", "guitar:21", "guitar:22", "guitar:23",
            "guitar:24", "mug:0", "mug:1", "mug:2", "mug:3", "mug:4", "mug:5", "mug:6", "mug:7",
            "mug:8", "mug:9", "mug:10", "mug:11", "mug:12", "mug:13", "mug:14", "mug:15",
            "mug:16", "mug:17", "mug:18", "mug:19", "mug:20", "mug:21", "mug:22", "mug:23",
            "mug:24", "objsim:mug", "ycb:019_pitcher_base", "objsim:bowl",
            "ycb:021_bleach_cleanser", "ycb:022_windex_bottle", "ycb:002_master_chef_can",
            "ycb:007_tuna_fish_can", "ycb:010_potted_meat_can", "ycb:065-a_cups",
            "ycb:065-c_cups", "ycb:065-e_cups", "ycb:065-g_cups", "ycb:065-i_cups",
            "ycb:065-j_cups", "objsim:cup", "objsim:camera"]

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
  samples_per_shape: 5120  # drawn per object per epoch, half inside / half outside
  balance_signs: true
  lr_network: 5.0e-4       # Adam, decoder (see header)
  lr_latent: 1.0e-3        # Adam, latent codes (as the paper)
  lr_factor: 0.9           # ReduceLROnPlateau on the epoch loss
  lr_patience: 10          # epochs
  clamp: 0.1               # clamped L1 delta (prediction and target)
  latent_init_std: 0.01    # latent codes ~ N(0, 0.01^2)
  code_reg_lambda: 1.0e-4  # ||z||^2 prior weight
  code_reg_warmup_epochs: 100
  bf16: true               # how the shipped prior was trained (AMX CPU); auto: float32 where the
                           # CPU has no bf16 matrix units, faster there (precision.py)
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
  bf16: auto               # bfloat16 on CPUs with bf16 matrix units, else float32 (precision.py)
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
  bf16: auto               # bfloat16 on CPUs with bf16 matrix units, else float32 (precision.py)
  keep_largest_component: false
