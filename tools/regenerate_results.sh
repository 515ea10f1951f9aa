#!/usr/bin/env bash
# Regenerate every table of docs/results.md with the shipped models (run once per change of
# shipped model, in the background: about 50 minutes on 2 cores). Each command's wall time goes
# to runs/regenerate_times.txt; per-run CSVs are copied to docs/results/, figures to docs/figures/.
#   nohup bash tools/regenerate_results.sh > runs/regenerate.log 2>&1 &
# OLD_PRIOR: a model folder to compare the real-object table against (default: none).
set -euo pipefail
cd "$(dirname "$0")/.."
set +u; source env.sh >/dev/null; set -u
mkdir -p runs docs/results docs/figures
TIMES=runs/regenerate_times.txt
: > "$TIMES"

timed() {  # timed NAME COMMAND...: run, log the wall time
  local name=$1; shift
  local t0=$SECONDS
  echo "== $name: $*"
  "$@"
  echo "$name $((SECONDS - t0)) s: $*" >> "$TIMES"
}

TOUCHES="1 5 10 20 40"
timed real_test evaluate --instances none --real test --touches $TOUCHES --workers 2 \
  --gallery docs/figures/gallery_real_test.png --output runs/eval_real_test
cp runs/eval_real_test/results.csv docs/results/real_test_cnn_accessible.csv
if [[ -n "${OLD_PRIOR:-}" ]]; then
  timed real_test_old_prior evaluate --instances none --real test --touches $TOUCHES --workers 2 \
    --deepsdf-dir "$OLD_PRIOR" --output runs/eval_real_test_old_prior
  cp runs/eval_real_test_old_prior/results.csv docs/results/real_test_old_prior.csv
fi
if [[ -d runs/deepsdf_cpu_noaug ]]; then
  timed real_test_noaug evaluate --instances none --real test --touches 5 10 20 --workers 2 \
    --deepsdf-dir runs/deepsdf_cpu_noaug --output runs/eval_real_test_noaug
  cp runs/eval_real_test_noaug/results.csv docs/results/real_test_noaug_ablation.csv
fi
timed unseen evaluate --instances 1000-1004 --touches $TOUCHES --seeds 0 --mode cnn --baselines \
  --workers 2 --output runs/eval_unseen
cp runs/eval_unseen/results.csv docs/results/unseen_cnn_accessible.csv
cp runs/eval_unseen/cd_vs_touches.png docs/figures/cd_vs_touches_unseen.png
timed seen evaluate --instances 0-4 --touches $TOUCHES --workers 2 --output runs/eval_seen
cp runs/eval_seen/results.csv docs/results/seen_cnn_accessible.csv
timed whole_surface evaluate --instances 1000-1004 --touches $TOUCHES --whole-surface --workers 2 \
  --output runs/eval_whole_surface
cp runs/eval_whole_surface/results.csv docs/results/unseen_cnn_whole_surface.csv
timed gallery_unseen evaluate --instances 1000 --touches 20 --workers 2 \
  --gallery docs/figures/gallery_unseen.png --output runs/gallery_unseen
timed gallery_seen evaluate --instances 0 --touches 20 --workers 2 \
  --gallery docs/figures/gallery_seen.png --output runs/gallery_seen
cp runs/gallery_seen/results.csv docs/results/gallery_seen.csv
timed latent_projection latent_projection --output docs/figures/latent_projection.png
timed pose evaluate --instances 1000-1004 --touches 20 --rotations none x:5 x:10 y:5 y:10 z:5 z:10 \
  --workers 2 --output runs/eval_pose
cp runs/eval_pose/results.csv docs/results/pose_sensitivity_unseen.csv
echo "== done"; cat "$TIMES"
