#!/usr/bin/env bash
# Regenerate every table of docs/results.md with the shipped models (run once per change of
# shipped model, in the background: hours on 2 cores; every evaluate resumes where it stopped, so
# an interrupted run continues when started again). Each command's wall time goes
# to runs/regenerate_times.txt; per-run CSVs are copied to docs/results/, figures to docs/figures/.
#   nohup bash tools/regenerate_results.sh > runs/regenerate.log 2>&1 &
# EXTRA_PRIORS: model folders to compare with the shipped one (real test split, unseen objects).
# ONLY: a regular expression of the step names to run (default: all), e.g. ONLY='real|unseen$'.
# REDO_OBJECTS: rerun only these objects' runs of each evaluate step (its output folder + _redo,
# no gallery) and splice their rows into the committed tables (tools/replace_rows.py), e.g. after
# one mesh was mended: REDO_OBJECTS=pybullet:mug ONLY='^placement_' bash tools/regenerate_...
set -euo pipefail
cd "$(dirname "$0")/.."
set +u; source env.sh >/dev/null; set -u
mkdir -p runs docs/results docs/figures
TIMES=runs/regenerate_times.txt  # appended: a resumed or partial run (ONLY) keeps the earlier lines
echo "# $(date -u +%FT%TZ) ONLY=${ONLY:-all} at $(git rev-parse --short HEAD 2>/dev/null || echo ?)" >> "$TIMES"

RAN=0  # whether the last step ran (keep copies only its outputs)
timed() {  # timed NAME COMMAND...: run, log the wall time
  local name=$1; shift
  RAN=0
  if [[ -n "${ONLY:-}" && ! "$name" =~ $ONLY ]]; then echo "== $name: skipped (ONLY)"; return; fi
  RAN=1
  if [[ -n "${REDO_OBJECTS:-}" ]]; then
    if [[ "$1" != evaluate ]]; then echo "== $name: skipped (REDO_OBJECTS)"; RAN=0; return; fi
    local args=("$1" --instances none) skip=""  # evaluate's default instances are objects too
    for a in "${@:2}"; do  # the objects swapped for REDO_OBJECTS, the output moved aside
      case "$skip" in
        drop) skip=""; continue ;;
        output) args+=("${a}_redo"); skip=""; continue ;;
      esac
      case "$a" in
        --instances|--real|--gallery) skip=drop ;;
        --output) args+=("$a"); skip=output ;;
        *) args+=("$a") ;;
      esac
    done
    # shellcheck disable=SC2206
    set -- "${args[@]}" --objects $REDO_OBJECTS
  fi
  local t0=$SECONDS
  echo "== $name: $*"
  "$@"
  echo "$name $((SECONDS - t0)) s: $*" >> "$TIMES"
}

keep() {  # keep SRC DST: copy a result into docs/ when the step before it ran (an older run's
  # file in runs/ must not overwrite the committed table of a step that was skipped)
  if [[ "$RAN" == 1 && -n "${REDO_OBJECTS:-}" ]]; then
    python tools/replace_rows.py --rows "$(dirname "$1")_redo/$(basename "$1")" --into "$2"
  elif [[ "$RAN" == 1 && -f "$1" ]]; then cp "$1" "$2"; fi
}

TOUCHES="1 5 10 20 40"
timed real_test evaluate --instances none --real test --touches $TOUCHES --workers 2 \
  --gallery docs/figures/gallery_real_test.png --output runs/eval_real_test
keep runs/eval_real_test/results.csv docs/results/real_test_cnn_accessible.csv
# The same with a 0.5 mm inward offset (not shipped; results.md, "Thin walls").
timed real_test_thin_walls evaluate --instances none --real test --touches $TOUCHES \
  --workers 2 --recon-config src/touchsdf_recon/config/ablations/recon_thin_walls.yaml \
  --output runs/eval_real_test_thin_walls
keep runs/eval_real_test_thin_walls/results.csv docs/results/real_test_thin_walls.csv
# The support prior (free space below the table and above the mirrored top; not shipped):
# results.md, "Real objects", the support bullet.
timed real_test_support evaluate --instances none --real test --touches $TOUCHES --workers 2 \
  --recon-config src/touchsdf_recon/config/ablations/recon_support.yaml \
  --output runs/eval_real_test_support
keep runs/eval_real_test_support/results.csv docs/results/real_test_support.csv
# The placement estimated with only the yaw open, told the true placement (not shipped):
# results.md, "Placement from touch", the yaw search at the told placement.
timed real_test_yaw_search evaluate --instances none --real test --touches $TOUCHES --workers 2 \
  --placement estimate \
  --recon-config src/touchsdf_recon/config/ablations/recon_placement_yaw_search.yaml \
  --output runs/eval_real_test_yaw_search
keep runs/eval_real_test_yaw_search/results.csv docs/results/real_test_yaw_search.csv
# Cold starts held for 300 iterations past the early stop (not shipped; results.md, "Cold starts
# that stop too early"): the real test split and the 12 unseen objects of the active/placement
# tables, warm chain with cold restarts.
COLD_MIN300=src/touchsdf_recon/config/ablations/recon_cold_min300.yaml
timed real_test_cold_min300 evaluate --instances none --real test --touches $TOUCHES \
  --workers 2 --recon-config $COLD_MIN300 --output runs/eval_real_test_cold300
keep runs/eval_real_test_cold300/results.csv docs/results/real_test_cold_min300.csv
timed unseen12_cold_min300 evaluate --instances 1000-1001 --touches $TOUCHES --workers 2 \
  --recon-config $COLD_MIN300 --output runs/eval_unseen12_cold300
keep runs/eval_unseen12_cold300/results.csv docs/results/unseen12_cold_min300.csv
# Cold starts chosen by held-out touches (results.md "Choosing among the cold start's fits by
# held-out touches"; not shipped), and what each candidate scored (tools/start_selection_study.py)
HOLDOUT=src/touchsdf_recon/config/ablations/recon_start_holdout.yaml
timed real_test_start_holdout evaluate --instances none --real test --touches $TOUCHES \
  --workers 2 --recon-config $HOLDOUT --output runs/holdout/real_test
keep runs/holdout/real_test/results.csv docs/results/real_test_start_holdout.csv
timed start_selection_study_real_test python tools/start_selection_study.py --real test \
  --output runs/holdout/study_real
keep runs/holdout/study_real/candidates.csv docs/results/start_selection_study_real_test.csv
# What the prior can express: its latent fit to each object's dense SDF samples (no touches).
timed prior_ceiling_real_test python tools/prior_ceiling.py --real test \
  --output runs/prior_ceiling/real_test
keep runs/prior_ceiling/real_test/results.csv docs/results/prior_ceiling_real_test.csv
timed prior_ceiling_unseen python tools/prior_ceiling.py --output runs/prior_ceiling/unseen12 \
  --objects bowl:1000 bowl:1001 bottle:1000 bottle:1001 camera:1000 camera:1001 jar:1000 \
  jar:1001 guitar:1000 guitar:1001 mug:1000 mug:1001
keep runs/prior_ceiling/unseen12/results.csv docs/results/prior_ceiling_unseen.csv
# One cold fit at 20 touches on the unseen objects: the protocol the other priors are compared in.
timed unseen_cold_fit evaluate --instances 1000-1004 --touches 20 --workers 2 \
  --output runs/eval_unseen_shipped_cold
keep runs/eval_unseen_shipped_cold/results.csv docs/results/unseen_cold_fit.csv
# Other priors to compare on the real test split and the unseen procedural objects (20 touches),
# e.g. EXTRA_PRIORS="runs/deepsdf_cpu_real runs/deepsdf_cpu_real_aug" (docs/results.md).
for prior in ${EXTRA_PRIORS:-}; do
  name=$(basename "$prior")
  timed "real_test_$name" evaluate --instances none --real test --touches $TOUCHES --workers 2 \
    --deepsdf-dir "$prior" --output "runs/eval_real_test_$name"
  keep "runs/eval_real_test_$name/results.csv" "docs/results/real_test_$name.csv"
  timed "unseen_$name" evaluate --instances 1000-1004 --touches 20 --workers 2 \
    --deepsdf-dir "$prior" --output "runs/eval_unseen_$name"
  keep "runs/eval_unseen_$name/results.csv" "docs/results/unseen_$name.csv"
done
timed unseen evaluate --instances 1000-1004 --touches $TOUCHES --seeds 0 --mode cnn --baselines \
  --workers 2 --output runs/eval_unseen
keep runs/eval_unseen/results.csv docs/results/unseen_cnn_accessible.csv
keep runs/eval_unseen/cd_vs_touches.png docs/figures/cd_vs_touches_unseen.png
timed seen evaluate --instances 0-4 --touches $TOUCHES --workers 2 --output runs/eval_seen
keep runs/eval_seen/results.csv docs/results/seen_cnn_accessible.csv
timed whole_surface evaluate --instances 1000-1004 --touches $TOUCHES --whole-surface --workers 2 \
  --output runs/eval_whole_surface
keep runs/eval_whole_surface/results.csv docs/results/unseen_cnn_whole_surface.csv
timed gallery_unseen evaluate --instances 1000 --touches 20 --workers 2 \
  --gallery docs/figures/gallery_unseen.png --output runs/gallery_unseen
timed gallery_seen evaluate --instances 0 --touches 20 --workers 2 \
  --gallery docs/figures/gallery_seen.png --output runs/gallery_seen
keep runs/gallery_seen/results.csv docs/results/gallery_seen.csv
timed latent_projection latent_projection --output docs/figures/latent_projection.png
timed pose evaluate --instances 1000-1004 --touches 20 --rotations none x:5 x:10 y:5 y:10 z:5 z:10 \
  --workers 2 --output runs/eval_pose
keep runs/eval_pose/results.csv docs/results/pose_sensitivity_unseen.csv
# Placement from touch (issue #13): what recon is told vs what it estimates, 20 touches, 12 unseen
# procedural + 10 real test objects; tools/placement_table.py makes results.md's table.
PLACED="--instances 1000-1001 --real test --touches 20 --seeds 0 --workers 2"
timed placement_known evaluate $PLACED --output runs/placement/known
keep runs/placement/known/results.csv docs/results/placement_known.csv
timed placement_known_2cm20any evaluate $PLACED --placement-error 0.02,0.2,any,0 \
  --output runs/placement/known_2cm20any
keep runs/placement/known_2cm20any/results.csv docs/results/placement_known_2cm20any.csv
timed placement_estimate_1cm10 evaluate $PLACED --placement estimate \
  --placement-error 0.01,0.1,0,0 --output runs/placement/est_1cm10
keep runs/placement/est_1cm10/results.csv docs/results/placement_estimate_1cm10.csv
timed placement_estimate_2cm20any evaluate $PLACED --placement estimate \
  --placement-error 0.02,0.2,any,0 --output runs/placement/est_2cm20any
keep runs/placement/est_2cm20any/results.csv docs/results/placement_estimate_2cm20any.csv
# the 2 cm / 20 % / any-yaw estimate under a placement ablation (ablations/recon_placement_NAME.yaml)
placement_ablation() {
  timed "placement_estimate_2cm20any_$1" evaluate $PLACED --placement estimate \
    --placement-error 0.02,0.2,any,0 \
    --recon-config "src/touchsdf_recon/config/ablations/recon_placement_$1.yaml" \
    --output "runs/placement/est_2cm20any_$1"
  keep "runs/placement/est_2cm20any_$1/results.csv" "docs/results/placement_estimate_2cm20any_$1.csv"
}
placement_ablation mean_code  # the search before matched codes and offsets
placement_ablation no_polish  # without the survivors' polish (shipped before)
# Known and estimate as shipped before session 22 (no sensor free space, the search ranked by
# its loss alone, every piece of the final mesh; ablations/recon_before_free_space.yaml)
BEFORE="--recon-config src/touchsdf_recon/config/ablations/recon_before_free_space.yaml"
timed placement_known_before_free_space evaluate $PLACED $BEFORE \
  --output runs/placement/known_before_free_space
keep runs/placement/known_before_free_space/results.csv \
  docs/results/placement_known_before_free_space.csv
timed placement_estimate_2cm20any_before_free_space evaluate $PLACED --placement estimate \
  --placement-error 0.02,0.2,any,0 $BEFORE --output runs/placement/est_2cm20any_before_free_space
keep runs/placement/est_2cm20any_before_free_space/results.csv \
  docs/results/placement_estimate_2cm20any_before_free_space.csv
timed placement_estimate_2cm20any_tilt10 evaluate $PLACED --placement estimate --estimate-tilt \
  --placement-error 0.02,0.2,any,10 --output runs/placement/est_2cm20any_tilt10
keep runs/placement/est_2cm20any_tilt10/results.csv \
  docs/results/placement_estimate_2cm20any_tilt10.csv
timed placement_estimate_2cm20any_tilt10_before_free_space evaluate $PLACED --placement estimate \
  --estimate-tilt --placement-error 0.02,0.2,any,10 $BEFORE \
  --output runs/placement/est_2cm20any_tilt10_before_free_space
keep runs/placement/est_2cm20any_tilt10_before_free_space/results.csv \
  docs/results/placement_estimate_2cm20any_tilt10_before_free_space.csv
timed placement_pose evaluate --instances 1000-1001 --touches 20 --placement estimate \
  --estimate-tilt --rotations none x:10 y:10 z:10 --workers 2 --output runs/placement/pose_estimate
keep runs/placement/pose_estimate/results.csv docs/results/pose_sensitivity_estimate.csv
# Active touch (issue #14): random vs active touch targets, both fitting after every touch as the
# live graph does, 12 unseen procedural + 10 real test objects; tools/active_touch_table.py makes
# results.md's tables and docs/figures/active_vs_random.png.
ACTIVE="--touches 1 5 10 20 --fit-every-touch --workers 2"
for strategy in random active; do
  for seed in 0 1 2; do  # seeds 1 and 2: tools/active_touch_table.py's _seed1, _seed2, _seeds0-2
    tag=$([ $seed = 0 ] || echo "_seed$seed")
    timed "active_${strategy}_unseen$tag" evaluate --instances 1000-1001 --seeds $seed \
      --strategy $strategy $ACTIVE --output "runs/active/${strategy}_unseen$tag"
    keep "runs/active/${strategy}_unseen$tag/results.csv" \
      "docs/results/active_${strategy}_unseen$tag.csv"
    timed "active_${strategy}_real_test$tag" evaluate --instances none --real test \
      --seeds $seed --strategy $strategy $ACTIVE --output "runs/active/${strategy}_real_test$tag"
    keep "runs/active/${strategy}_real_test$tag/results.csv" \
      "docs/results/active_${strategy}_real_test$tag.csv"
  done
done
# 24 more procedural objects for the same comparison (instances 1005-1008, seed 0; no active-touch
# choice was made on them): tools/active_touch_table.py's _1005-1008 and, with 1000-1001, _1000-1008
for strategy in random active; do
  timed "active_${strategy}_unseen_1005-1008" evaluate --instances 1005-1008 --seeds 0 \
    --strategy $strategy $ACTIVE --output "runs/active/${strategy}_unseen_1005-1008"
  keep "runs/active/${strategy}_unseen_1005-1008/results.csv" \
    "docs/results/active_${strategy}_unseen_1005-1008.csv"
done
# An active-touch configuration on one seed, both object sets, beside the shipped random runs of
# that seed (tools/active_touch_table.py's variant _NAME): steps active_NAME_SPLIT[_seedN], rows
# results/active_active_SPLIT_NAME[_seedN].csv, runs in runs/active/DIR_SPLIT[_seedN]
active_runs() {  # NAME SEED "TOUCH COUNTS" "EVALUATE OPTIONS" [DIR, default NAME]
  local name=$1 seed=$2 counts=$3 options=$4 dir=${5:-$1} split objects tag
  tag=$([ "$seed" = 0 ] || echo "_seed$seed")
  for split in unseen real_test; do
    objects=$([ $split = unseen ] && echo "--instances 1000-1001" || echo "--instances none --real test")
    # shellcheck disable=SC2086
    timed "active_${name}_${split}$tag" evaluate $objects --seeds "$seed" --strategy active \
      --touches $counts --fit-every-touch --workers 2 $options \
      --output "runs/active/${dir}_${split}$tag"
    keep "runs/active/${dir}_${split}$tag/results.csv" \
      "docs/results/active_active_${split}_${name}$tag.csv"
  done
}
# The active ablations below were made before session 31, beside the candidate pool then shipped
# (proposals from the decoder's whole box: their recon files pin it; 16 targets considered per
# touch: SMALL_POOL_TOUCH), so that each differs from that rule in its own change alone.
SMALL_POOL_TOUCH="--touch-config src/touchsdf_sim/config/ablations/touch_active_small_pool.yaml"
active_ablation() {  # NAME: ablations/recon_active_NAME.yaml on seed 0, 1 to 20 touches
  active_runs "$1" 0 "1 5 10 20" \
    "--recon-config src/touchsdf_recon/config/ablations/recon_active_$1.yaml $SMALL_POOL_TOUCH" \
    "active_$1"
}
active_ablation 1cm  # candidates 1 cm from every touch, as shipped until session 23 (2.5 cm since)
active_ablation 4cm  # 4 cm (not shipped)
active_runs_1005_1008() {  # NAME "EVALUATE OPTIONS": the 24 objects 1005-1008 (variant _NAME_1005-1008)
  # shellcheck disable=SC2086
  timed "active_$1_unseen_1005-1008" evaluate --instances 1005-1008 --seeds 0 --strategy active \
    $ACTIVE $2 --output "runs/active/active_$1_unseen_1005-1008"
  keep "runs/active/active_$1_unseen_1005-1008/results.csv" \
    "docs/results/active_active_unseen_$1_1005-1008.csv"
}
# The control: active's candidates in a random order (what the scoring adds over a blind choice
# on the estimate; --strategy random samples the true surface), on all 36 procedural objects
active_ablation uniform
active_runs_1005_1008 uniform \
  "--recon-config src/touchsdf_recon/config/ablations/recon_active_uniform.yaml $SMALL_POOL_TOUCH"
# The candidate pool shipped until session 31: proposals from the decoder's whole [-1, 1]^3
# (about 5x fewer on the surface than the shipped [-0.6, 0.6]^3) and 16 targets considered per
# touch (64 shipped; most decisions then fell back to a random touch). Until session 31 these
# were the rows of the shipped steps above, and the shipped ones those of this pair as "pool".
SMALL_POOL="--recon-config src/touchsdf_recon/config/ablations/recon_active_small_pool.yaml \
  $SMALL_POOL_TOUCH"
active_runs small_pool 0 "1 5 10 20" "$SMALL_POOL" active_small_pool
active_runs_1005_1008 small_pool "$SMALL_POOL"
active_runs small_pool 1 "1 5 10 20" "$SMALL_POOL" active_small_pool  # variants _small_pool_seedN
active_runs small_pool 2 "1 5 10 20" "$SMALL_POOL" active_small_pool
# Active touch with the cold starts held 300 iterations (real test split only; not shipped; its
# rows were made before session 31 with the small pool, which this one recon file cannot also
# name: a rerun uses the shipped pool)
timed active_cold_min300_real_test evaluate --instances none --real test --strategy active \
  $ACTIVE --recon-config $COLD_MIN300 --output runs/active_real_cold300
keep runs/active_real_cold300/results.csv docs/results/active_active_real_test_cold_min300.csv
# Active touch with the committee of the cold start's other fits (unseen objects only; not
# shipped: results.md, "Active touch", "A committee of the cold start's other fits")
timed active_committee_unseen evaluate --instances 1000-1001 --strategy active $ACTIVE \
  --recon-config src/touchsdf_recon/config/ablations/recon_active_committee.yaml \
  $SMALL_POOL_TOUCH --output runs/active/active_committee_unseen
keep runs/active/active_committee_unseen/results.csv docs/results/active_active_unseen_committee.csv
active_ablation committee_0.02  # the committee's term as a tie-break (weight 0.02; not shipped)
# Active touch with every touch at a suggestion (touch.active_random_every 0; not shipped)
active_runs no_random 0 "1 5 10 20" \
  "--touch-config src/touchsdf_sim/config/ablations/touch_active_no_random.yaml \
  --recon-config src/touchsdf_recon/config/ablations/recon_active_small_pool.yaml" active_no_random
# Active touch with free-space candidates (not shipped: ablations/recon_active_free_space.yaml),
# seeds 0-2 (1 and 2 since session 28)
for seed in 0 1 2; do
  active_runs free_space $seed "1 5 10 20" \
    "--recon-config src/touchsdf_recon/config/ablations/recon_active_free_space.yaml $SMALL_POOL_TOUCH"
done
# Active touch scored by the surface variance a touch is expected to remove (active_touch.objective
# surface_variance; not shipped): seed 0 to 10 touches, seed 1 to 20
SURFACE_VARIANCE="--recon-config src/touchsdf_recon/config/ablations/recon_active_surface_variance.yaml \
  $SMALL_POOL_TOUCH"
active_runs surface_variance 0 "1 5 10" "$SURFACE_VARIANCE"
active_runs surface_variance 1 "1 5 10 20" "$SURFACE_VARIANCE"
# Candidates pressed from above exempt from the held-up test (active_touch.top_normal_z; not
# shipped), on four jars beside the shipped rule run the same way, then only those within 1 cm
# of the placement's vertical axis (top_radius_m), on the jars and on two mugs (session 31: one
# worker). top_step STEP DIR CSV "EVALUATE OPTIONS": runs/active/DIR -> docs/results/CSV.csv
top_step() {
  # shellcheck disable=SC2086
  timed "$1" evaluate $4 --output "runs/active/$2"
  keep "runs/active/$2/results.csv" "docs/results/$3.csv"
}
TOP=src/touchsdf_recon/config/ablations/recon_active_top
TOP_OPTIONS="--instances none --seeds 0 --strategy active --touches 1 5 10 20 --fit-every-touch \
  --workers 1 --objects"
TOP_JARS="$TOP_OPTIONS jar:1000 jar:1001 jar:1005 jar:1006"
TOP_MUGS="$TOP_OPTIONS mug:1000 mug:1001"
top_step active_top_jars_shipped top_jars_shipped active_top_jars_shipped "$TOP_JARS"
top_step active_top_jars top_jars active_top_jars_top "$TOP_JARS --recon-config $TOP.yaml"
top_step active_top_jars_centre top_jars_centre active_top_jars_top_centre \
  "$TOP_JARS --recon-config ${TOP}_centre.yaml"
top_step active_top_mugs_shipped top_mugs_shipped active_top_mugs_shipped "$TOP_MUGS"
top_step active_top_mugs_centre top_mugs_centre active_top_mugs_top_centre \
  "$TOP_MUGS --recon-config ${TOP}_centre.yaml"
# The table judged by the sensor's geometry instead of the candidate's height
# (ablations/recon_active_sensor_height.yaml: min_height_m 0, table_clearance_m 0.001; not
# shipped): the cups' floors pressed from above, beside the shipped rule run the same way (one
# worker each, the two side by side). sensor_height_pair NAME "EVALUATE OPTIONS": steps
# active_sensor_height[_NAME]_shipped and active_sensor_height[_NAME], runs in
# runs/active/sensor_height[_NAME][_shipped], rows of the same names.
SENSOR_HEIGHT="--recon-config src/touchsdf_recon/config/ablations/recon_active_sensor_height.yaml"
SENSOR_HEIGHT_RUNS="--instances none --strategy active --touches 1 5 10 --fit-every-touch"
sensor_height_pair() {
  local tag=${1:+_$1}
  top_step "active_sensor_height${tag}_shipped" "sensor_height${tag}_shipped" \
    "active_sensor_height${tag}_shipped" "$2"
  top_step "active_sensor_height$tag" "sensor_height$tag" "active_sensor_height$tag" \
    "$2 $SENSOR_HEIGHT"
}
# Session 32, seed 0: mugs, jars and bowls of instances 1000-1001 and 1005-1008 (bowls
# 1000-1001), then the real test meshes with a floor low in a cavity (two mugs, a bowl, two cups)
REAL_CAVITIES="ycb:025_mug pybullet:mug ycb:024_bowl ycb:065-d_cups ycb:065-h_cups"
sensor_height_pair "" "$SENSOR_HEIGHT_RUNS --seeds 0 --workers 1 --objects mug:1000 mug:1001 \
  mug:1005 mug:1006 mug:1007 mug:1008 jar:1000 jar:1001 jar:1005 jar:1006 jar:1007 jar:1008 \
  bowl:1000 bowl:1001"
sensor_height_pair real "$SENSOR_HEIGHT_RUNS --seeds 0 --workers 1 --objects $REAL_CAVITIES"
# Session 33: the rest of seed 0's active set, whose candidates the rule can change too (any
# below 2 cm, or 2-2.4 cm up with a downward normal): the other 22 procedural objects of
# 1000-1001 and 1005-1008 and the other 5 real test meshes
sensor_height_pair others "$SENSOR_HEIGHT_RUNS --seeds 0 --workers 1 --objects bottle:1000 \
  bottle:1001 camera:1000 camera:1001 guitar:1000 guitar:1001 bottle:1005 bottle:1006 \
  bottle:1007 bottle:1008 camera:1005 camera:1006 camera:1007 camera:1008 guitar:1005 guitar:1006 \
  guitar:1007 guitar:1008 bowl:1005 bowl:1006 bowl:1007 bowl:1008"
sensor_height_pair real_others "$SENSOR_HEIGHT_RUNS --seeds 0 --workers 1 --objects \
  genesis:camera objsim:waterbottle objsim:wineglass ycb:005_tomato_soup_can \
  ycb:006_mustard_bottle"
# ... and seeds 1 and 2 of the objects with a low floor: mugs, jars and bowls of 1000-1001 and
# the five real cavities (seed 2 had not been run to the end when session 33 stopped: no rows of
# it are committed)
CAVITIES="mug:1000 mug:1001 jar:1000 jar:1001 bowl:1000 bowl:1001 $REAL_CAVITIES"
for seed in 1 2; do
  sensor_height_pair "cavities_seed$seed" \
    "$SENSOR_HEIGHT_RUNS --seeds $seed --workers 1 --objects $CAVITIES"
done
# ... and with the body's axis a whole radius from the predicted surface
# (ablations/recon_active_sensor_height_clear1.yaml; seed 1 of the cavities, two workers: beside
# the seed-1 rows of both rules above)
top_step active_sensor_height_clear1_cavities_seed1 sensor_height_clear1_cavities_seed1 \
  active_sensor_height_clear1_cavities_seed1 "$SENSOR_HEIGHT_RUNS --seeds 1 --workers 2 \
  --objects $CAVITIES \
  --recon-config src/touchsdf_recon/config/ablations/recon_active_sensor_height_clear1.yaml"
# Sensor noise (issue #15): per-pixel Gaussian noise on the simulated penetration maps, both
# perception paths, 12 unseen procedural objects + mug:1003, 20 touches; perception segments the
# contact first (contact_segmentation), and once without it at 0.1 mm. tools/noise_table.py makes
# docs/perception.md's table. NOISE_WORKERS: evaluate workers (default 2).
for mode in cnn analytic; do
  for noise in 0 0.05 0.1 0.3; do
    timed "noise_${mode}_${noise}" evaluate --instances 1000-1001 --objects mug:1003 --touches 20 \
      --mode $mode --image-noise-mm $noise --workers "${NOISE_WORKERS:-2}" \
      --output "runs/noise/${mode}_${noise}"
    keep "runs/noise/${mode}_${noise}/results.csv" "docs/results/noise_${mode}_${noise}.csv"
  done
  timed "noise_${mode}_0.1_unsegmented" evaluate --instances 1000-1001 --objects mug:1003 \
    --touches 20 --mode $mode --image-noise-mm 0.1 --no-segmentation \
    --workers "${NOISE_WORKERS:-2}" --output "runs/noise/${mode}_0.1_unsegmented"
  keep "runs/noise/${mode}_0.1_unsegmented/results.csv" \
    "docs/results/noise_${mode}_0.1_unsegmented.csv"
done
# The same with the noise-tuned CNN (models/touch_cnn_cpu_noise: cnn_cpu_noise.yaml, the
# shipped CNN fine-tuned on noisy, segmented maps), for the rows beside the shipped one.
TUNED=src/touchsdf_perception/models/touch_cnn_cpu_noise
for noise in 0 0.1 0.3; do
  timed "noise_cnn_tuned_${noise}" evaluate --instances 1000-1001 --objects mug:1003 \
    --touches 20 --mode cnn --cnn-dir $TUNED --image-noise-mm $noise \
    --workers "${NOISE_WORKERS:-2}" --output "runs/noise/cnn_tuned_shipped_${noise}"
  keep "runs/noise/cnn_tuned_shipped_${noise}/results.csv" "docs/results/noise_cnn_tuned_${noise}.csv"
done
echo "== done"; cat "$TIMES"
