#!/usr/bin/env bash
# The exact recipe of the bundled model danceanyway/assets/demo.pt: the paper's networks at the
# paper's sizes, trained on Dance with Melody (Tang et al. 2018) with the "dance" recipe, then
# fine-tuned with a genre input on Dance with Melody and AIST++ street dance (MotionMind).
#
#   1. the training cache (danceanyway prepare --dwm)
#   2. BPS, RPS and the trajectory predictor on that RPS, one stage after the other (the ballroom model)
#   3. the cache of both datasets, with every sequence's genre (prepare --dwm --motionmind)
#   4. the three stages again from the ballroom model (--init), with the genre input (--genres):
#      the 14-genre model (GENRES=0 stops after step 2: the ballroom model without genres), and
#      beside it, on the other core, the no-genre networks (--genres-at-inputs)
#   5. one file: the genre networks, with the no-genre networks attached for songs danced
#      without --genre, their "no genre" vector set to the ballroom genres' mean
#      (scripts/attach_no_genre.py) -> danceanyway/assets/demo.pt (refused if over 25 MB)
#
# Stage 4 (docs/design/genres.md): the genre vectors start at zero, so the fine-tuning starts from
# the ballroom model itself; street genres' short clips are repeated (ClipDataset balance_genres);
# a fifth of the clips hide their genre ("no genre asked"); RPS gets the genre before every block
# (FiLM). Epochs 3 / 8 / 1. The no-genre networks get the genre at their inputs only, RPS 4
# epochs (3 / 4 / 1): without --genre they dance the ballroom songs closer to the dancers than the
# FiLM networks' "no genre" slot, which raises both hands (docs/findings/genre-fidelity.md).
#
# The dance recipe (docs/design/training.md) standardises the audio inputs and gives RPS song positions
# (a random place per training clip), which is what stops every window from dancing the same
# template, and weighs RPS's GAN term at 0.5 (the paper: 0.05), which makes it commit to a step
# instead of averaging it away. Epochs 10 / 8 / 4: BPS validation is best at epoch 2 (it
# over-fits 27 sequences after that); RPS keeps its last epoch (the dwm_targets measures on the
# validation songs at epochs 4, 6 and 8 are best at 8); the trajectory predictor gives only the
# heights by default (the travel comes from the feet), 4 epochs.
#
# Sized for 2 CPU cores: about 55 min for the ballroom model (BPS ~9 min, RPS ~34 min, trajectory
# ~11 min, with the cache; docs/benchmarks.md) and about 62 more for the genres. One intra-op thread per process: the runs are then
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
MOTIONMIND=${MOTIONMIND:-../shared/datasets/aist-motionmind/clips}  # the AIST++ MotionMind clips
GENRES=${GENRES:-1}                                # 1: fine-tune with genres (dwm data only)
G_BPS_EPOCHS=${G_BPS_EPOCHS:-3}
G_RPS_EPOCHS=${G_RPS_EPOCHS:-8}
G_TRAJ_EPOCHS=${G_TRAJ_EPOCHS:-1}
N_RPS_EPOCHS=${N_RPS_EPOCHS:-4}                    # the no-genre networks' RPS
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
LOSSES="$WORK/run"  # the run whose losses.png is drawn
if [ "$RPS_SEED" != "$SEED" ]; then
    mkdir -p "$WORK/run2"
    [ -d "$WORK/run2/bps" ] || cp -r "$WORK/run/bps" "$WORK/run2/"
    dance train --data "$WORK/cache" --out "$WORK/run2" --preset "$PRESET" --recipe "$RECIPE" --seed "$RPS_SEED" \
        --device cpu --resume --stage rps --epochs "$RPS_EPOCHS" --lr "$RPS_LR"
    rm -rf "$WORK/final"
    "$PY" scripts/assemble_model.py --data "$WORK/cache" --out "$WORK/final" --preset "$PRESET" --recipe "$RECIPE" \
        bps="$WORK/run" rps="$WORK/run2" traj="$WORK/run"
    MODEL="$WORK/final/model.pt"
    LOSSES="$WORK/final"
fi

if [ "$GENRES" = "1" ] && [ "$DATA" = "dwm" ]; then
    dance prepare --dwm "$DWM" --motionmind "$MOTIONMIND" --out "$WORK/cache_genres" --quiet
    tuned=(--data "$WORK/cache_genres" --out "$WORK/genres" --preset "$PRESET" --recipe "$RECIPE" --seed "$SEED"
           --device cpu --resume --genres --init "$MODEL")
    inputs=(--data "$WORK/cache_genres" --out "$WORK/no_genre" --preset "$PRESET" --recipe "$RECIPE" --seed "$SEED"
            --device cpu --resume --genres --genres-at-inputs --init "$MODEL")
    no_genre() {
        dance train "${inputs[@]}" --stage bps  --epochs "$G_BPS_EPOCHS"
        dance train "${inputs[@]}" --stage rps  --epochs "$N_RPS_EPOCHS" --lr "$RPS_LR"
        dance train "${inputs[@]}" --stage traj --epochs "$G_TRAJ_EPOCHS" --lr "$TRAJ_LR"
    }
    mkdir -p "$WORK/no_genre"
    echo "train_demo: the no-genre networks train beside the genre networks; their log: $WORK/no_genre/train.log"
    no_genre > "$WORK/no_genre/train.log" 2>&1 &
    side=$!
    dance train "${tuned[@]}" --stage bps  --epochs "$G_BPS_EPOCHS"
    dance train "${tuned[@]}" --stage rps  --epochs "$G_RPS_EPOCHS" --lr "$RPS_LR"
    dance train "${tuned[@]}" --stage traj --epochs "$G_TRAJ_EPOCHS" --lr "$TRAJ_LR"
    wait "$side" || { echo "train_demo: the no-genre networks failed; see $WORK/no_genre/train.log" >&2; exit 1; }
    "$PY" scripts/attach_no_genre.py "$WORK/genres/model.pt" "$WORK/no_genre/model.pt" "$WORK/demo.pt"
    MODEL="$WORK/demo.pt"
    LOSSES="$WORK/genres"
fi

size=$(stat -c %s "$MODEL")
if [ "$size" -gt $((MAX_MB * 1024 * 1024)) ]; then
    echo "train_demo: $MODEL is $((size / 1024 / 1024)) MB, over the ${MAX_MB} MB limit of the bundled model" >&2
    exit 1
fi
"$PY" scripts/plot_losses.py "$LOSSES" --out "$LOSSES/losses.png" >/dev/null
if [ "$INSTALL" = "1" ]; then
    tmp=$(mktemp danceanyway/assets/.demo.pt.XXXXXX)
    cp "$MODEL" "$tmp" && mv "$tmp" danceanyway/assets/demo.pt
    echo "installed danceanyway/assets/demo.pt ($((size / 1024)) KB)"
fi
echo "train_demo: done in $(( ($(date +%s) - start) / 60 )) min; model file $MODEL"
