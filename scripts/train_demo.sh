#!/usr/bin/env bash
# The exact recipe of the bundled demo checkpoint danceanyway/assets/demo.pt.
#
#   1. a procedural AIST++-layout dataset (danceanyway synth-data)
#   2. the training cache (danceanyway prepare)
#   3. BPS, RPS and the trajectory predictor, one stage after the other (danceanyway train)
#   4. RUN/model.pt -> danceanyway/assets/demo.pt (refused if over 25 MB)
#
# Sized to finish in under 60 minutes on 2 CPU cores. Measured with the stage running alone on
# one core (paper preset, 2209 training clips, batch 8, validation included): data ~1 min, one
# epoch of BPS ~15-20 s, RPS ~100-140 s, trajectory ~40 s -> 30 / 12 / 12 epochs
# ~ 9 + 24 + 8 min ~ 42 min in all (docs/benchmarks.md has the measured times of the run that
# made the bundled model).
# benchmarks/bench_train.py measures the per-stage throughput on another machine. The model
# file is ~5.3 MB. Every step resumes: rerunning the
# script after an interruption continues where it stopped. Override any setting from the
# environment, e.g. a quick end-to-end check:
#
#   WORK=/tmp/demo-check SEQUENCES=4 SECONDS_PER_SEQ=10 BPS_EPOCHS=1 RPS_EPOCHS=1 TRAJ_EPOCHS=1 \
#       INSTALL=0 scripts/train_demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
WORK=${WORK:-runs/demo}
SEQUENCES=${SEQUENCES:-60}
SECONDS_PER_SEQ=${SECONDS_PER_SEQ:-30}
PRESET=${PRESET:-paper}
BPS_EPOCHS=${BPS_EPOCHS:-30}
RPS_EPOCHS=${RPS_EPOCHS:-12}
TRAJ_EPOCHS=${TRAJ_EPOCHS:-12}
# The paper trains the trajectory predictor for 700 epochs at lr 1e-5; with a 12-epoch budget that
# lr barely moves it, so the demo uses 3e-4 for this stage (every other setting is the paper's).
TRAJ_LR=${TRAJ_LR:-3e-4}
SEED=${SEED:-0}
INSTALL=${INSTALL:-1}          # 1: copy the model file to danceanyway/assets/demo.pt
MAX_MB=25

dance() { "$PY" -m danceanyway "$@"; }

start=$(date +%s)
if [ ! -f "$WORK/data/synth.json" ]; then  # written last: present means complete
    dance synth-data "$WORK/data" --sequences "$SEQUENCES" --seconds "$SECONDS_PER_SEQ" --seed "$SEED" --quiet
fi
dance prepare --aist "$WORK/data" --music "$WORK/data/wav" --out "$WORK/cache" --quiet

# --resume: a finished stage is skipped, an interrupted one continues from its last.pt.
dance train --data "$WORK/cache" --out "$WORK/run" --stage bps  --preset "$PRESET" --epochs "$BPS_EPOCHS"  --seed "$SEED" --device cpu --resume
dance train --data "$WORK/cache" --out "$WORK/run" --stage rps  --preset "$PRESET" --epochs "$RPS_EPOCHS"  --seed "$SEED" --device cpu --resume
dance train --data "$WORK/cache" --out "$WORK/run" --stage traj --preset "$PRESET" --epochs "$TRAJ_EPOCHS" --lr "$TRAJ_LR" --seed "$SEED" --device cpu --resume

size=$(stat -c %s "$WORK/run/model.pt")
if [ "$size" -gt $((MAX_MB * 1024 * 1024)) ]; then
    echo "train_demo: $WORK/run/model.pt is $((size / 1024 / 1024)) MB, over the ${MAX_MB} MB limit of the bundled model" >&2
    exit 1
fi
"$PY" scripts/plot_losses.py "$WORK/run" --out "$WORK/run/losses.png" >/dev/null
if [ "$INSTALL" = "1" ]; then
    tmp=$(mktemp danceanyway/assets/.demo.pt.XXXXXX)
    cp "$WORK/run/model.pt" "$tmp" && mv "$tmp" danceanyway/assets/demo.pt
    echo "installed danceanyway/assets/demo.pt ($((size / 1024)) KB)"
fi
echo "train_demo: done in $(( ($(date +%s) - start) / 60 )) min; run folder $WORK/run"
