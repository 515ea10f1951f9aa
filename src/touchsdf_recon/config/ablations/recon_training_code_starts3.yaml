# The shipped recon.yaml with one change (keys not named here keep the shipped values: the code's
# defaults equal config/recon.yaml, tests/test_cold_restarts.py): every cold start also fits from
# the 3 training codes that best explain the samples (docs/results.md, "Several starting codes").
#   evaluate ... --recon-config src/touchsdf_recon/config/ablations/recon_training_code_starts3.yaml
training_code_starts: 3
