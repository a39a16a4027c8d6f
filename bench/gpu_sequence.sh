#!/bin/sh
# Sequences on the GPU in one call (after ../shared/GPU.md's staging): the moving-light frame, 240
# frames of sun_sweep at 1920x1080 / 256 planes with beauty, fog and depth as half floats, and all
# layers as float32; each bench/sequence.py run writes its JSON under $OUT. Then aa's adaptive
# multisampling on the GPU's path: what it lists and how near it stays to lighting every sample,
# and its cost against the plain frame.
set -e
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm --format=csv,noheader || true
nproc
FRAMES=${FRAMES:-240}
python3 bench/moving_profile.py --device cuda:0 --profile "$OUT/moving_profile.txt" | head -48
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$FRAMES" \
    --layers beauty:half,fog:half,depth --out /tmp --json "$OUT/sequence_h100_half.json"
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$((FRAMES / 2))" \
    --no-compressions --out /tmp --json "$OUT/sequence_h100_float.json"
python3 bench/aa_adaptive.py --device cuda:0 | tee "$OUT/aa_adaptive_gpu.txt"
python3 bench/modes.py --device cuda:0 --scenes dusty_room,sun_sweep --repeats 9 | tee "$OUT/modes_gpu.txt"
