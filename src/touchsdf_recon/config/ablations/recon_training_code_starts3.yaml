# Training-code starts without cold restarts, as measured before both shipped (keys not named
# here keep the shipped values, tests/test_cold_restarts.py): every cold start (here only the
# first fit of a chain) also fits from the 3 training codes that best explain the samples
# (docs/results.md, "How the shipped configuration was found").
#   evaluate ... --recon-config src/touchsdf_recon/config/ablations/recon_training_code_starts3.yaml
cold_restarts: false
training_code_starts: 3
