#!/bin/sh
# A session's GPU measurements in one call on the GPU machine (after Warp's wheel is staged there, in two pieces over two calls):
#   sh bench/tuning/gpu_all.sh tune [BASE]   launch settings (gpu_tune.py) here, and the default one of the
#                                     tree BASE (a `git archive` of an earlier commit), side by side
#   sh bench/tuning/gpu_all.sh perf          perf.py's tables, then its sweep
#   sh bench/tuning/gpu_all.sh ab TREE...    a small light's cost (gpu_ab.py) in this tree and each TREE
#                                     (git archives of other commits' fogvol/), in two rounds of turns
#   sh bench/tuning/gpu_all.sh session       what one call of a short lease can hold, most wanted first:
#                                     the chunk settings (tune, $SETTINGS), perf.py's tables, gpu_ab.py;
#                                     each step under its own time limit, so a slow one leaves the rest
# Results go to $OUT (the device tool's folder), else out/gpu.
set -e
OUT=${OUT:-out/gpu}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm,temperature.gpu --format=csv,noheader || true
case "$1" in
tune)
    if [ -n "$2" ]; then
        # BASE gets this tree's bench/ and scenes/ (its own fogvol/ is what is timed)
        if [ ! -d "$2/fogvol/render" ] || [ "$(cd "$2" && pwd)" = "$(pwd)" ]; then
            echo "gpu_all.sh: BASE must be another tree holding fogvol/ (git archive of a commit with fogvol/render/ and RenderOptions)" >&2
            exit 2
        fi
        rm -rf "$2/bench" "$2/scenes" && cp -r bench scenes "$2/"
        (cd "$2" && python3 bench/tuning/gpu_tune.py --device cuda:0 --settings default --json "$OUT/tune_base.json")
    fi
    python3 bench/tuning/gpu_tune.py --device cuda:0 --settings "${SETTINGS:-default,regs72,regs64}" --json "$OUT/tune.json"
    ;;
ab)
    shift
    for t in "$@"; do
        if [ ! -d "$t/fogvol/render" ] || [ "$(cd "$t" && pwd)" = "$(pwd)" ]; then
            echo "gpu_all.sh: each TREE must be another tree holding fogvol/ (git archive of a commit with fogvol/render/ and RenderOptions)" >&2
            exit 2
        fi
        rm -rf "$t/bench" "$t/scenes" && cp -r bench scenes "$t/"
    done
    for round in 1 2; do
        python3 bench/tuning/gpu_ab.py --label "this tree" --json "$OUT/ab_this_$round.json"
        for t in "$@"; do
            (cd "$t" && python3 bench/tuning/gpu_ab.py --label "$t" --json "$OUT/ab_$(basename "$t")_$round.json")
        done
    done
    ;;
session)
    timeout "${TUNE_S:-260}" python3 bench/tuning/gpu_tune.py --device cuda:0 \
        --settings "${SETTINGS:-default,min8,chunks896,min16}" --json "$OUT/tune.json" || echo "tune: exit $?"
    timeout "${PERF_S:-200}" python3 bench/perf.py --device cuda:0 --json "$OUT/perf_h100.json" || echo "perf: exit $?"
    timeout "${AB_S:-90}" python3 bench/tuning/gpu_ab.py --label "this tree" --json "$OUT/ab_this.json" || echo "ab: exit $?"
    ;;
perf)
    python3 bench/perf.py --device cuda:0 --json "$OUT/perf_h100.json"
    python3 bench/perf.py --device cuda:0 --sweep --json "$OUT/sweep_h100.json"
    ;;
*)
    echo "usage: sh bench/tuning/gpu_all.sh tune [BASE] | perf | ab TREE... | session" >&2
    exit 2
    ;;
esac
