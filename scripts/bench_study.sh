#!/bin/sh
# Speed of `rigscope study` (issue 14): an 8000-sample Monte Carlo of the
# quarter car over 300 frequencies (target < 5 s on two cores) and a
# 100 x 100 contour of the Table 3.1 rig (target < 2 s). Whole-process
# wall time, median of 5, measured with farm-bench when it is on PATH.
# Usage: scripts/bench_study.sh [path/to/rigscope]
set -eu
BIN=${1:-target/release/rigscope}
run() {
    if command -v farm-bench >/dev/null 2>&1; then
        farm-bench -n 5 --timeout 600 -- "$@"
    else
        /usr/bin/time -f "%e s wall, %M KiB peak" "$@" >/dev/null
    fi
}
echo "Monte Carlo: quarter-car-direct, 8000 samples, 300 frequencies, m1 and k1 at 20 %"
run "$BIN" study montecarlo --rig quarter-car-direct --amplitude-m 0.035 \
    --vary model.m1_kg=20% --vary model.k1_n_per_m=20% --samples 8000 --seed 1 \
    --freq-points 300 --format json
echo "Contour: thesis-2dof-halbach, field_t x coil_length_m, 100 x 100 points"
run "$BIN" study sweep --rig thesis-2dof-halbach --amplitude-m 0.002 --coil-length-m 110.2 \
    --resonance 1 --param field_t --from 0.1 --to 1.3 --points 100 \
    --param2 coil_length_m --from2 50 --to2 400 --points2 100 --format json
