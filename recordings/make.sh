#!/bin/sh
# Rebuilds the small shipped recordings that the `--help` examples and
# tests/help_examples.rs use (see README.md here). Run from the checkout's
# top directory with `rigscope` on PATH (`cargo install --path .`) and a
# Python with numpy, scipy and soundfile (e.g. ~/.cache/rigscope-venv).
set -eu
PY=${PYTHON:-python3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# daq.csv: what the bench's serial DAQ board prints (t_s,a_base,a_top,
# a_bottom,v_load), here the simulated Table 3.1 rig with its sensor noise
# on a 1-40 Hz random base motion, 10 s at 250 Hz, exported by `convert
# --wide` and the time column turned from ns into the board's seconds.
rigscope simulate --rig rigs/thesis-2dof-bench.toml \
    --excitation random:from_hz=1,to_hz=40,rms_m=0.001,seed=7 \
    --duration-s 10 --rate-hz 250 --out "$tmp/daq.mcap"
rigscope convert "$tmp/daq.mcap" --out "$tmp/daq-wide.csv" --wide
awk -F, 'NR == 1 { print "t_s,a_base,a_top,a_bottom,v_load"; next }
    { printf "%.3f,%.4g,%.4g,%.4g,%.4g\n", $1 / 1e9, $2, $3, $4, $5 }' \
    "$tmp/daq-wide.csv" > recordings/daq.csv

# shaker.wav: the same samples as a 4-channel 16-bit WAV at 250 Hz, each
# channel scaled by its `full_scale` in rigs/thesis-2dof-wav.toml.
"$PY" recordings/make_wav.py recordings/daq.csv recordings/shaker.wav

# hammer.csv: an impact-hammer test of the Table 3.1 masses (no harvester
# coupling), simulated exactly by recordings/make_hammer.py.
"$PY" recordings/make_hammer.py recordings/hammer.csv

# truncated.mcap: a recording cut short, as a killed `record` leaves it
# (for `rigscope recover`): 4 s of the shaker rig, its first 40 000 bytes.
rigscope simulate --rig rigs/thesis-2dof-shaker.toml \
    --excitation chirp:from_hz=1,to_hz=30,amplitude_m=0.002,sweep_s=4 \
    --duration-s 4 --rate-hz 500 --out "$tmp/full.mcap"
head -c 40000 "$tmp/full.mcap" > recordings/truncated.mcap

# road-quarter-car.mcap: a road test with no road channel, the quarter car
# of rigs/quarter-car-road.toml (wheel and body accelerations, travel,
# voltage, current, each with its noise) on an ISO 8608 class C road at
# 40 km/h, 15 s at 1 kHz.
rigscope simulate --rig rigs/quarter-car-road.toml \
    --excitation road:class=C,speed_kmh=40,seed=7 \
    --duration-s 15 --rate-hz 1000 --out recordings/road-quarter-car.mcap --force
