# Cold restarts with 3 training-code starts: the configuration validated before it shipped, now
# the same as the shipped recon.yaml (kept so the validation commands in docs/results.md run).
cold_restarts: true
training_code_starts: 3
