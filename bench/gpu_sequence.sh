#!/bin/sh
# Sequences on the GPU in one call (after ../shared/GPU.md's staging): the moving-light frame, 240
# frames of sun_sweep at 1920x1080 / 256 planes with beauty, fog and depth as half floats, and all
# layers as float32; each bench/sequence.py run writes its JSON under $OUT.
set -e
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm --format=csv,noheader || true
nproc
FRAMES=${FRAMES:-240}
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$FRAMES" \
    --layers beauty:half,fog:half,depth --out /tmp --json "$OUT/sequence_h100_half.json"
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$((FRAMES / 2))" \
    --no-compressions --out /tmp --json "$OUT/sequence_h100_float.json"
