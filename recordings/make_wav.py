"""Writes daq.csv's four channels as a 16-bit WAV (see make.sh).

Each channel is divided by its `full_scale` in rigs/thesis-2dof-wav.toml,
so rigscope reading the WAV gets the physical values back to within
1/32768 of full scale.
"""
import sys

import numpy as np
import soundfile

FULL_SCALE = [100.0, 100.0, 100.0, 1.0]  # a_base, a_top, a_bottom, v_load

data = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1)
t = data[:, 0]
rate = round(1.0 / np.median(np.diff(t)))
samples = data[:, 1:] / np.array(FULL_SCALE)
assert np.abs(samples).max() < 1.0, "a channel exceeds its full scale"
soundfile.write(sys.argv[2], samples, rate, subtype="PCM_16")
