#!/usr/bin/env bash
# The exact recipe of the bundled model danceanyway/assets/demo.pt: the paper's networks at the
# paper's sizes, trained on Dance with Melody (Tang et al. 2018) with the "dance" recipe.
#
#   1. the training cache (danceanyway prepare --dwm)
#   2. BPS, RPS (seed 0) and the trajectory predictor on that RPS, one stage after the other
#   3. RPS again with seed 2, on the same BPS (RUN2)
#   4. RUN2/model.pt = BPS + RPS seed 2 + the trajectory predictor of step 2
#   5. -> danceanyway/assets/demo.pt (refused if over 25 MB)
#
# Why two RPS trainings: at 8 epochs the RPS seed decides how often the dancer lifts a leg into
# poses ballroom dancers never take, the largest part of FID_g. Three RPS seeds were trained on the
# same BPS and the one with the best FID_k and FID_g on the *validation* songs (seed 2) was kept;
# its trajectory predictor is the one trained against seed 0's RPS (also the better of the two
# on validation). docs/results.md has every candidate on the val and test songs.
#
# Sized for 2 CPU cores: about 70 min (BPS 20 epochs ~11 min, each RPS 8 epochs ~16-23 min,
# trajectory 20 epochs ~16 min; docs/benchmarks.md). One intra-op thread per process: the runs
# are then bit-reproducible on CPU. Every step resumes: rerunning the script after an
# interruption continues where it stopped. Override any setting from the environment, e.g. the
# paper's exact losses, or the procedural dataset instead of DWM:
#
#   RECIPE=paper WORK=runs/demo-paper scripts/train_demo.sh
#   DATA=synth WORK=runs/demo-synth scripts/train_demo.sh
#   WORK=/tmp/demo-check BPS_EPOCHS=1 RPS_EPOCHS=1 TRAJ_EPOCHS=1 INSTALL=0 scripts/train_demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
WORK=${WORK:-runs/demo}
DATA=${DATA:-dwm}                                  # dwm | synth
DWM=${DWM:-../shared/datasets/dance-with-melody}   # the Dance-with-Melody folder
SEQUENCES=${SEQUENCES:-60}                         # synth only
SECONDS_PER_SEQ=${SECONDS_PER_SEQ:-30}             # synth only
PRESET=${PRESET:-paper}
RECIPE=${RECIPE:-dance}
BPS_EPOCHS=${BPS_EPOCHS:-20}
RPS_EPOCHS=${RPS_EPOCHS:-8}
TRAJ_EPOCHS=${TRAJ_EPOCHS:-20}
# RPS (G and D) at lr 3e-4: the paper's 1e-4 is sized for 250 epochs, and after 8 it is still far
# from the dancers' speed (docs/design.md). RECIPE=paper keeps the paper's 1e-4.
if [ "$RECIPE" = "paper" ]; then RPS_LR=${RPS_LR:-1e-4}; else RPS_LR=${RPS_LR:-3e-4}; fi
# The paper trains the trajectory predictor for 700 epochs at lr 1e-5; with a 10-epoch budget that
# lr barely moves it, so the demo uses 3e-4 for this stage (20 epochs: FID_k 82 -> 62 over 10).
TRAJ_LR=${TRAJ_LR:-3e-4}
SEED=${SEED:-0}
RPS_SEED=${RPS_SEED:-2}        # the RPS kept (chosen on the val split, see above); = SEED: one RPS only
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} MKL_NUM_THREADS=${MKL_NUM_THREADS:-1}
INSTALL=${INSTALL:-1}          # 1: copy the model file to danceanyway/assets/demo.pt
MAX_MB=25

dance() { "$PY" -m danceanyway "$@"; }

start=$(date +%s)
if [ "$DATA" = "synth" ]; then
    if [ ! -f "$WORK/data/synth.json" ]; then  # written last: present means complete
        dance synth-data "$WORK/data" --sequences "$SEQUENCES" --seconds "$SECONDS_PER_SEQ" --seed "$SEED" --quiet
    fi
    dance prepare --aist "$WORK/data" --music "$WORK/data/wav" --out "$WORK/cache" --quiet
else
    dance prepare --dwm "$DWM" --out "$WORK/cache" --quiet
fi

# --resume: a finished stage is skipped, an interrupted one continues from its last.pt.
common=(--data "$WORK/cache" --out "$WORK/run" --preset "$PRESET" --recipe "$RECIPE" --seed "$SEED" --device cpu --resume)
dance train "${common[@]}" --stage bps  --epochs "$BPS_EPOCHS"
dance train "${common[@]}" --stage rps  --epochs "$RPS_EPOCHS" --lr "$RPS_LR"
dance train "${common[@]}" --stage traj --epochs "$TRAJ_EPOCHS" --lr "$TRAJ_LR"
MODEL="$WORK/run/model.pt"
if [ "$RPS_SEED" != "$SEED" ]; then
    mkdir -p "$WORK/run2"
    [ -d "$WORK/run2/bps" ] || cp -r "$WORK/run/bps" "$WORK/run2/"
    dance train --data "$WORK/cache" --out "$WORK/run2" --preset "$PRESET" --recipe "$RECIPE" --seed "$RPS_SEED" \
        --device cpu --resume --stage rps --epochs "$RPS_EPOCHS" --lr "$RPS_LR"
    rm -rf "$WORK/final"
    "$PY" scripts/assemble_model.py --data "$WORK/cache" --out "$WORK/final" --preset "$PRESET" --recipe "$RECIPE" \
        bps="$WORK/run" rps="$WORK/run2" traj="$WORK/run"
    MODEL="$WORK/final/model.pt"
fi

size=$(stat -c %s "$MODEL")
if [ "$size" -gt $((MAX_MB * 1024 * 1024)) ]; then
    echo "train_demo: $MODEL is $((size / 1024 / 1024)) MB, over the ${MAX_MB} MB limit of the bundled model" >&2
    exit 1
fi
"$PY" scripts/plot_losses.py "$WORK/run" --out "$WORK/run/losses.png" >/dev/null
if [ "$INSTALL" = "1" ]; then
    tmp=$(mktemp danceanyway/assets/.demo.pt.XXXXXX)
    cp "$MODEL" "$tmp" && mv "$tmp" danceanyway/assets/demo.pt
    echo "installed danceanyway/assets/demo.pt ($((size / 1024)) KB)"
fi
echo "train_demo: done in $(( ($(date +%s) - start) / 60 )) min; model file $MODEL"
