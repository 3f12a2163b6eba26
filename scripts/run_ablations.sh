#!/usr/bin/env bash
# The recipe behind docs/results.md: the full model and the paper's three Table-1 ablations
# (-BPS, -RTC, -rand = fixed RTC reference), trained with the SAME budget (preset, epochs, seed,
# data) on the procedural dataset, each scored by `danceanyway evaluate`, merged into one table.
#
#   scripts/run_ablations.sh                       # defaults below
#   EPOCHS=2 SEQUENCES=6 SEQ_SECONDS=10 EVAL_SECONDS=5 WORK=/tmp/abl scripts/run_ablations.sh
#
# Shared work, stated explicitly:
#   * the dataset and the training cache are built once;
#   * the BPS stage is trained ONCE (in $WORK/runs/full) and copied into the -RTC and -rand runs.
#     This is exact, not an approximation: BPS is trained before RPS, on ground-truth beat poses,
#     and neither RTC nor its reference segment enters its loss, so each of those runs would
#     train the identical BPS. The -BPS run trains no BPS at all (that is the ablation).
#   * the trajectory predictor is NOT shared: it is trained on the outputs of each run's own
#     frozen RPS, so it differs between variants.
# Rerunning the script resumes: finished stages are skipped (--resume), reports are redone.
set -euo pipefail

WORK=${WORK:-runs/ablations}
PRESET=${PRESET:-tiny}          # network sizes, identical for every variant
EPOCHS=${EPOCHS:-20}            # epochs of every stage, identical for every variant
SEQUENCES=${SEQUENCES:-40}      # procedural dataset: sequences (10% val, 10% test)
SEQ_SECONDS=${SEQ_SECONDS:-20}  # ... and seconds per sequence
EVAL_SECONDS=${EVAL_SECONDS:-20}  # seconds generated per test song, and the FID window
SEED=${SEED:-0}
# The paper's trajectory lr (1e-5) is sized for 700 epochs; at EPOCHS it leaves the predictor
# untrained (dances drift away), so the trajectory stage of every variant uses TRAJ_LR.
TRAJ_LR=${TRAJ_LR:-3e-4}
DEVICE=${DEVICE:-auto}
MAX_STEPS=${MAX_STEPS:-}        # optional cap on optimiser steps per stage (smoke tests only)
PYTHON=${PYTHON:-python}

da() { "$PYTHON" -m danceanyway "$@"; }
DATA="$WORK/data"; CACHE="$WORK/cache"; RUNS="$WORK/runs"; REPORTS="$WORK/reports"
TRAIN=(--data "$CACHE" --preset "$PRESET" --epochs "$EPOCHS" --seed "$SEED" --device "$DEVICE" --resume --quiet --recipe "${RECIPE:-paper}")
if [[ -n "$MAX_STEPS" ]]; then TRAIN+=(--max-steps "$MAX_STEPS"); fi

# 1. data (written once; synth-data is deterministic in --seed) and the training cache
if [[ ! -f "$DATA/synth.json" ]]; then
  da synth-data "$DATA" --sequences "$SEQUENCES" --seconds "$SEQ_SECONDS" --seed "$SEED" --quiet
fi
da prepare --aist "$DATA" --music "$DATA/wav" --out "$CACHE" --quiet

# 2. BPS, trained once for the three variants that have one
da train "${TRAIN[@]}" --out "$RUNS/full" --stage bps --ablation none

# 3. RPS and trajectory of every variant
for variant in full no-rtc fixed-ref; do
  ablation=$([[ $variant == full ]] && echo none || echo "$variant")
  if [[ $variant != full ]]; then
    mkdir -p "$RUNS/$variant/bps"
    cp "$RUNS/full/bps/best.pt" "$RUNS/full/bps/last.pt" "$RUNS/$variant/bps/"
  fi
  da train "${TRAIN[@]}" --out "$RUNS/$variant" --stage rps --ablation "$ablation"
  da train "${TRAIN[@]}" --out "$RUNS/$variant" --stage traj --ablation "$ablation" --lr "$TRAJ_LR"
done
da train "${TRAIN[@]}" --out "$RUNS/no-bps" --stage rps --ablation no-bps
da train "${TRAIN[@]}" --out "$RUNS/no-bps" --stage traj --ablation no-bps --lr "$TRAJ_LR"

# 4. the Table-1 protocol for each (test+val, first EVAL_SECONDS of each song, 60 fps)
declare -A LABEL=([full]="DanceAnyWay" [no-bps]="− BPS" [no-rtc]="− RTC" [fixed-ref]="− rand (fixed RTC reference)")
for variant in full no-bps no-rtc fixed-ref; do
  da evaluate --aist "$DATA" --music "$DATA/wav" --checkpoint "$RUNS/$variant/model.pt" \
    --out "$REPORTS/$variant" --split test+val --seconds "$EVAL_SECONDS" --seed "$SEED" \
    --device "$DEVICE" --label "${LABEL[$variant]}" --overwrite --quiet
done

# 5. one table: the GT row, then the four models
"$PYTHON" "$(dirname "$0")/results_table.py" \
  "$REPORTS/full=${LABEL[full]}" "$REPORTS/no-bps=${LABEL[no-bps]}" \
  "$REPORTS/no-rtc=${LABEL[no-rtc]}" "$REPORTS/fixed-ref=${LABEL[fixed-ref]}" \
  --budget "preset $PRESET, $EPOCHS epochs per stage, seed $SEED, $SEQUENCES procedural sequences x $SEQ_SECONDS s" \
  | tee "$WORK/results.md"
