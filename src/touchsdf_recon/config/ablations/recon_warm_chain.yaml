# The shipped recon.yaml with the fit shipped before the real-object prior (keys not named here
# keep the shipped values): the warm chain alone, no cold restarts, no training-code starts.
# Used with models/deepsdf_cpu_procedural to reproduce the tables measured before that change
# (docs/results.md, "One model for all categories" and the *_shipped_before.csv rows).
cold_restarts: false
training_code_starts: 0
