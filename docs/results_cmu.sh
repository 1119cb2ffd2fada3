#!/usr/bin/env bash
# The real-data run of docs/results.md: CPU-sized LSTM1/2/3 and the variants on the CMU files
# (CMU 01_01 from fairmotion + the Xia set retargeted to the CMU skeleton, 29 shared joints,
# 120 fps), a bounded time per model, then Table 1 and Figs. 1-3 over 400-frame generations.
# Usage: bash docs/results_cmu.sh [OUT]   (data from $MOTIONZOO_BVH_DIR, default ../shared/data/bvh)
set -euo pipefail
DATA="${MOTIONZOO_BVH_DIR:-../shared/data/bvh}"
OUT="${1:-runs/cmu}"
BUDGET="${BUDGET:-150}"          # seconds of training per model
COMMON=(--data "$DATA/cmu_fairmotion" "$DATA/xia_deep_motion_editing" --joints shared
        --val 0.15 --test 0.25 --seed 3 --cm-per-unit 5.644 --time-budget "$BUDGET"
        --epochs 1000 --patience 10 --verbose 2)
train() { motionzoo train "$1" --out "$OUT/$2" "${COMMON[@]}" step=10 "${@:3}"; }
train lstm1_small    lstm1_small
train lstm2_small    lstm2_small
train lstm3_small    lstm3_small
train lstm3_residual lstm3_residual_256 units=256
train gru3           gru3_256           units=256
train lstm3_seq      lstm3_seq_256      units=256
train lstm3_fk       lstm3_fk_256       units=256
train zero_velocity  zero_velocity
motionzoo evaluate "$OUT"/lstm1_small "$OUT"/lstm2_small "$OUT"/lstm3_small "$OUT"/lstm3_residual_256 \
    "$OUT"/gru3_256 "$OUT"/lstm3_seq_256 "$OUT"/lstm3_fk_256 "$OUT"/zero_velocity \
    --out "$OUT/evaluation" --n-frames 400 --n-seeds 500 --mode window
