#!/bin/sh
# Every GPU measurement of sequences and modes in one call (after Warp's wheel is staged there, in two pieces over two calls):
# where a moving-light frame's time goes; 240 frames of sun_sweep at 1920x1080 / 256 planes with
# beauty, fog and depth as half floats, then every layer as float32 with ZIP and with ZSTD (each
# bench/sequence.py run writes its JSON under $OUT); aa's adaptive multisampling on the GPU's
# path (what it lists, how near it stays to lighting every sample); and each mode's cost against
# the plain frame at 640x360 and at 1920x1080.
set -e
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm --format=csv,noheader || true
nproc
FRAMES=${FRAMES:-240}
python3 bench/moving_profile.py --device cuda:0 --profile "$OUT/moving_profile.txt" > "$OUT/moving.txt"
head -12 "$OUT/moving.txt"
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$FRAMES" \
    --layers beauty:half,fog:half,depth --out /tmp --json "$OUT/sequence_gpu_half.json"
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$((FRAMES / 2))" \
    --no-compressions --out /tmp --json "$OUT/sequence_gpu_float.json"
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "$((FRAMES / 2))" \
    --compression zstd --no-compressions --out /tmp --json "$OUT/sequence_gpu_float_zstd.json"
python3 bench/aa_adaptive.py --device cuda:0 | tee "$OUT/aa_adaptive_gpu.txt"
python3 bench/modes.py --device cuda:0 --scenes dusty_room,sun_sweep --repeats 9 | tee "$OUT/modes_gpu.txt"
python3 bench/modes.py --device cuda:0 --scenes dusty_room,sun_sweep --repeats 9 --resolution 1920x1080 \
    | tee "$OUT/modes_gpu_1080p.txt"
