# The shipped recon.yaml with two changes (other keys keep the shipped values): a cold restart
# whenever the touch count has doubled, and every cold start also fits from the 3 training codes
# that best explain the samples, in one batched fit (docs/results.md, "Real objects": the best
# configuration measured on the real test split, with the procedural + real train prior).
cold_restarts: true
training_code_starts: 3
