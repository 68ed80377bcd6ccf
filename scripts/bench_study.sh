#!/bin/sh
# Speed of `rigscope study` (issue 14): an 8000-sample Monte Carlo of the
# quarter car over 300 frequencies (target < 5 s on two cores), a 100 x 100
# contour of the Table 3.1 rig (target < 2 s), the Taguchi L8 of the half
# car, and the road study of section 5.4 (3 classes x 10 seeds x 100 s).
#
# Whole-process times from /usr/bin/time, RUNS runs each (default 5): wall
# seconds, CPU seconds (user + system) and peak memory, with the load
# average read before each run. On a shared machine the wall time depends
# on the load: read the CPU seconds beside it (on two idle cores, wall is
# about CPU / 2 for a study that keeps both busy).
# Usage: scripts/bench_study.sh [path/to/rigscope] [RUNS]
set -eu
BIN=${1:-target/release/rigscope}
RUNS=${2:-5}
OUT=$(mktemp)
trap 'rm -f "$OUT"' EXIT
run() {
    i=0
    while [ "$i" -lt "$RUNS" ]; do
        load=$(cut -d' ' -f1-3 /proc/loadavg)
        if ! /usr/bin/time -o "$OUT" -f "%e s wall, %U + %S s CPU, %M KiB peak" "$@" >/dev/null 2>&1; then
            echo "  FAILED: $(cat "$OUT"): $*" >&2
            exit 1
        fi
        echo "  $(cat "$OUT"), load average before: $load"
        i=$((i + 1))
    done
}
echo "Monte Carlo: quarter-car-direct, 8000 samples, 300 frequencies, m1 and k1 at 20 %"
run "$BIN" study montecarlo --rig quarter-car-direct --amplitude-m 0.035 \
    --vary model.m1_kg=20% --vary model.k1_n_per_m=20% --samples 8000 --seed 1 \
    --freq-points 300 --format json
echo "Contour: thesis-2dof-halbach, field_t x coil_length_m, 100 x 100 points"
run "$BIN" study sweep --rig thesis-2dof-halbach --amplitude-m 0.002 --coil-length-m 110.2 \
    --resonance 1 --param field_t --from 0.1 --to 1.3 --points 100 \
    --param2 coil_length_m --from2 50 --to2 400 --points2 100 --format json
echo "Taguchi L8: half-car-indirect, Table 5.1's seven factors"
run "$BIN" study taguchi --rig half-car-indirect --amplitude-m 0.01 --design L8 \
    --factor k2=model.front.k2_n_per_m,model.rear.k2_n_per_m=15000,30000 \
    --factor c2=model.front.c2_ns_per_m,model.rear.c2_ns_per_m=500,1500 \
    --factor k1=model.front.k1_n_per_m,model.rear.k1_n_per_m=100000,200000 \
    --factor ke=harvester.bl_tm=1,10 \
    --factor c1=model.front.c1_ns_per_m,model.rear.c1_ns_per_m=100,300 \
    --factor R=harvester.coil_resistance_ohm,harvester.load_resistance_ohm=10,200 \
    --factor j=drive.gear_ratio=10,30 --format json
echo "Road: half-car-indirect, classes A, C, E at 20 km/h, 10 seeds x 100 s at 500 Hz"
run "$BIN" study road --rig half-car-indirect --class A,C,E --speed-kmh 20 \
    --duration-s 100 --seeds 10 --format json
