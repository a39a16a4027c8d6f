#!/bin/sh
# The GPU's measurements of interleaved planes as the default, in one call (after Warp's wheel is
# staged there): jittered against uniform planes at 1920x1080 / 128 and 256 planes (time and error,
# bench/jitter.py), a moving-light frame with the defaults and with
# uniform planes, in turns (bench/moving_profile.py), and 240 frames
# of sun_sweep at 1920x1080 / 256 planes written as half floats (bench/sequence.py).
set -e
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm --format=csv,noheader || true
nproc
python3 bench/jitter.py --device cuda:0 --resolution 1920x1080 --planes-list 128,256 --repeats 9 | tee "$OUT/jitter_gpu.txt"
for run in 1 2; do  # in turns: the host's speed varies from run to run
    python3 bench/moving_profile.py --device cuda:0 > "$OUT/moving_jittered_$run.txt"
    head -8 "$OUT/moving_jittered_$run.txt"
    python3 bench/moving_profile.py --device cuda:0 --no-jitter > "$OUT/moving_uniform_$run.txt"
    head -8 "$OUT/moving_uniform_$run.txt"
done
python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "${FRAMES:-240}" \
    --layers beauty:half,fog:half,depth --out /tmp --json "$OUT/sequence_gpu_half.json" | tail -8
