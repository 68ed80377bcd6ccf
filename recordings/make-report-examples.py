#!/usr/bin/env python3
"""Make the report examples: a stepped-sine recording and a load series of
the Table 3.1 rig (recordings/thesis-2dof-lab.toml), simulated with
`rigscope simulate` step by step, concatenated, given seeded Gaussian
sensor noise (0.5 % of each channel's RMS) and converted to MCAP with
`rigscope convert`. Run from the checkout's top directory:

    RIGSCOPE=target/release/rigscope recordings/make-report-examples.py

Needs numpy (the rigscope venv has it)."""
import csv, io, os, re, subprocess, sys, tempfile
import numpy as np

RIGSCOPE = os.environ.get("RIGSCOPE", "target/release/rigscope")
RIG = "recordings/thesis-2dof-lab.toml"
RATE = 250.0
# (frequency Hz, base amplitude m, seconds): five steps across both modes
# at 2 mm, then 7 Hz at 1, 2 and 4 mm (thesis Fig 3.9).
STEPS = [(4.0, 0.002, 6), (6.5, 0.002, 6), (9.0, 0.002, 6), (12.0, 0.002, 6), (18.0, 0.002, 6),
         (7.0, 0.001, 6), (7.0, 0.002, 6), (7.0, 0.004, 6)]
# Load series: 12 Hz, 2 mm, 8 s at each load (thesis Fig 3.11).
LOADS = [3.0, 10.0, 30.0]
COLUMNS = {"x_base": "base_displacement_m", "a_top": "top_acceleration_m_per_s2",
           "x_rel": "relative_displacement_m", "v_rel": "relative_velocity_m_per_s",
           "f_coil": "force_n", "v_load": "voltage_v", "f_shaker": "base_force_n"}


def simulate(rig, freq, amp, seconds):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "step.csv")
        subprocess.run([RIGSCOPE, "simulate", "--rig", rig, "--excitation",
                        f"sine:freq_hz={freq},amplitude_m={amp}", "--duration-s", str(seconds),
                        "--rate-hz", str(RATE), "--out", out], check=True, capture_output=True)
        rows = list(csv.DictReader(open(out)))
    rows = rows[:int(seconds * RATE)]
    return {k: np.array([float(r[c]) for r in rows]) for k, c in COLUMNS.items()}


def write(parts, rig, out, seed):
    cols = {k: np.concatenate([p[k] for p in parts]) for k in COLUMNS}
    rng = np.random.default_rng(seed)
    n = len(cols["x_base"])
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "run.csv")
        with open(path, "w") as f:
            f.write("t_s," + ",".join(COLUMNS) + "\n")
            noisy = {k: v + 0.005 * np.sqrt(np.mean(v * v)) * rng.standard_normal(n) for k, v in cols.items()}
            for i in range(n):
                f.write(f"{i / RATE:.6f}," + ",".join(f"{noisy[k][i]:.6e}" for k in COLUMNS) + "\n")
        subprocess.run([RIGSCOPE, "convert", path, "--rig", rig, "--out", out], check=True)


def main():
    write([simulate(RIG, f, a, s) for f, a, s in STEPS], RIG, "recordings/stepped-sine.mcap", 1)
    text = open(RIG).read()
    for k, load in enumerate(LOADS):
        with tempfile.TemporaryDirectory() as d:
            rig = os.path.join(d, "thesis-2dof-lab.toml")
            open(rig, "w").write(re.sub(r"load_resistance_ohm = [0-9.]+", f"load_resistance_ohm = {load}", text))
            write([simulate(rig, 12.0, 0.002, 8)], rig, f"recordings/load-{load:g}ohm.mcap", 10 + k)


if __name__ == "__main__":
    sys.exit(main())
