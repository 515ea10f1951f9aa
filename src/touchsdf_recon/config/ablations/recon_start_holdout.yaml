# Cold starts chosen by touches held out, not by fit loss (start_selection.py; the other keys
# keep the shipped values): each of a cold start's fits (warm chain, mean code, 3 training
# codes) is refitted 100 warm iterations without one of 5 folds of touches and scored on it.
#   evaluate ... --recon-config src/touchsdf_recon/config/ablations/recon_start_holdout.yaml
start_selection:
  mode: holdout
