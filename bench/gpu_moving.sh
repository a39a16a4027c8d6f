#!/bin/sh
# The GPU's measurements of a moving light's frame, in one call (after Warp's wheel is staged
# there): bench/moving_profile.py on this tree and, where baseline_tmp/ holds an older tree
# (git archive of fogvol, bench and scenes), on that one, in turns; then 240 frames of sun_sweep
# at 1920x1080 / 256 planes written as half floats (bench/sequence.py).
set -e
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm --format=csv,noheader || true
nproc
for run in ${RUNS:-1 2 3}; do  # in turns: the host's speed varies from run to run
    python3 bench/moving_profile.py --device cuda:0 > "$OUT/moving_new_$run.txt"
    echo "new $run"; head -6 "$OUT/moving_new_$run.txt" | tail -4
    if [ -d baseline_tmp ]; then
        (cd baseline_tmp && python3 bench/moving_profile.py --device cuda:0) > "$OUT/moving_old_$run.txt"
        echo "old $run"; head -4 "$OUT/moving_old_$run.txt" | tail -2
    fi
done
sed -n '/host time by stage/,/until idle/p;/320x180/,/^$/p' "$OUT/moving_new_1.txt" | head -40
if [ -n "${FRAMES:-240}" ] && [ "${FRAMES:-240}" != 0 ]; then
    python3 bench/sequence.py --device cuda:0 --resolution 1920x1080 --planes 256 --frames "${FRAMES:-240}" \
        --layers beauty:half,fog:half,depth --out /tmp --json "$OUT/sequence_gpu_half.json" | tail -8
fi
