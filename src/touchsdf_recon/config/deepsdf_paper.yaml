# DeepSDF experiment spec: the `paper` configuration (TouchSDF Table 2 + appendix recipe).
# Meant for a GPU; on 2 CPU cores one epoch over 150 objects takes ~10 minutes.
# Train:  train_deepsdf --experiment runs/deepsdf_paper --spec src/touchsdf_recon/config/deepsdf_paper.yaml
# Units: the normalised object frame (bounding box centred, diagonal 1, SDF domain [-1, 1]^3).

data:
  dir: data/sdf            # folder written by make_sdf_dataset (see sdf_data.yaml)
  objects: []              # subset of the dataset's objects; [] = all of them

decoder:                   # Table 2
  latent_size: 128         # latent code z
  hidden_width: 512        # 8 hidden FC layers of width 512, ReLU
  num_layers: 8
  skip_layers: [4]         # layer 4 (0-based) sees [h (324), latent (128), gamma(x) (60)] = 512
  positional_encoding: true
  num_frequencies: 10      # gamma(x): sin/cos(2^(i-1) pi x), i = 1..10, per coordinate = 60 values
  include_xyz: false       # Table 2's input is 188 = 128 + 60: no raw xyz
  weight_norm: true        # as in DeepSDF and the TouchSDF code
  dropout: 0.0             # Table 2 lists no dropout
  output_tanh: true        # tanh output

training:                  # TouchSDF appendix (DeepSDF's auto-decoder recipe)
  epochs: 150
  batch_points: 20864      # points per optimiser step
  samples_per_shape: 35000 # every object's full sample set per epoch
  balance_signs: true      # half inside / half outside per object (DeepSDF)
  lr_network: 1.0e-5       # Adam, decoder
  lr_latent: 1.0e-3        # Adam, latent codes
  lr_factor: 0.9           # ReduceLROnPlateau
  lr_patience: 10          # epochs
  clamp: 0.1               # clamped L1: prediction and target clamped to +-0.1
  latent_init_std: 0.01    # latent codes ~ N(0, 0.01^2)
  code_reg_lambda: 1.0e-4  # 1/sigma^2 ||z||^2 prior weight (DeepSDF's CodeRegularizationLambda)
  code_reg_warmup_epochs: 100  # weight ramps as min(1, epoch / 100)
  bf16: false              # full precision (GPU recipe)
  checkpoint_every: 10     # epochs
  num_threads: 0           # 0 = torch default
  seed: 0

latent_fit:                # test-time optimisation, appendix E
  lr: 5.0e-4               # Adam on the latent code only
  max_iterations: 1000
  max_iterations_warm: 1000
  lr_warm: null            # warm-start lr; null = lr
  clamp: 0.1
  reg_weight: 1.0e-4       # ||z||^2 weight
  init: mean               # start from the mean training latent ("random": N(0, init_std^2))
  init_std: 0.01
  scheduler: plateau       # ReduceLROnPlateau on the windowed loss
  lr_factor: 0.5
  lr_patience: 5           # windows
  points_per_iteration: 0  # 0 = all points every iteration
  bf16: false
  window: 20               # iterations per loss window
  tol: 0.0                 # 0 = no early stop: always the full 1000 iterations
  min_iterations: 0
  seed: 0

meshing:
  resolution: 256          # cells per axis over [box_min, box_max]^3
  coarse_resolution: 32    # coarse-to-fine starts here, refining x2 per level
  box_min: -1.0
  box_max: 1.0
  margin: 1.5              # refine cells with min |sdf| < margin x cell diagonal
  mode: coarse_to_fine     # or dense (every grid point; reference)
  batch_points: 16384
  bf16: false
