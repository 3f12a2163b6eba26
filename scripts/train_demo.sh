#!/usr/bin/env bash
# The exact recipe of the bundled model danceanyway/assets/demo.pt: the paper's networks at the
# paper's sizes, trained on Dance with Melody (Tang et al. 2018) with the "dance" recipe.
#
#   1. the training cache (danceanyway prepare --dwm)
#   2. BPS, RPS and the trajectory predictor on that RPS, one stage after the other
#   3. -> danceanyway/assets/demo.pt (refused if over 25 MB)
#
# The dance recipe (docs/design/training.md) standardises the audio inputs and gives RPS song positions
# (a random place per training clip), which is what stops every window from dancing the same
# template, and weighs RPS's GAN term at 0.5 (the paper: 0.05), which makes it commit to a step
# instead of averaging it away. Epochs 10 / 8 / 4: BPS validation is best at epoch 2 (it
# over-fits 27 sequences after that); RPS keeps its last epoch (the dwm_targets measures on the
# validation songs at epochs 4, 6 and 8 are best at 8); the trajectory predictor gives only the
# heights by default (the travel comes from the feet), 4 epochs.
#
# Sized for 2 CPU cores: about 55 min (BPS ~9 min, RPS ~34 min, trajectory ~11 min, with the
# cache; docs/benchmarks.md). One intra-op thread per process: the runs are then
# bit-reproducible on CPU. Every step resumes: rerunning the script after an interruption
# continues where it stopped. Override any setting from the environment, e.g. the paper's exact
# losses, or the procedural dataset instead of DWM:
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
BPS_EPOCHS=${BPS_EPOCHS:-10}
RPS_EPOCHS=${RPS_EPOCHS:-8}
TRAJ_EPOCHS=${TRAJ_EPOCHS:-4}
# RPS (G and D) at lr 3e-4: the paper's 1e-4 is sized for 250 epochs, and after 8 it is still far
# from the dancers' speed (docs/findings/paper-recipe-mean-pose.md). RECIPE=paper keeps the paper's 1e-4.
if [ "$RECIPE" = "paper" ]; then RPS_LR=${RPS_LR:-1e-4}; else RPS_LR=${RPS_LR:-3e-4}; fi
# The paper trains the trajectory predictor for 700 epochs at lr 1e-5; with a few epochs that lr
# barely moves it, so the demo uses 3e-4 for this stage.
TRAJ_LR=${TRAJ_LR:-3e-4}
SEED=${SEED:-0}
RPS_SEED=${RPS_SEED:-$SEED}  # another value: a second RPS of that seed on the same BPS, assembled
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
