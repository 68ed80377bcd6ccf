"""An impact-hammer test of the thesis Table 3.1 rig (see make.sh).

The two masses, with the stiffness and damping of
rigs/thesis-2dof-hammer.toml (m1 3.99 kg, m2 1.59 kg, k1 9188, k2 8666
N/m, c1 12, c2 50 N s/m), are hit on the top mass twice, 10 s apart, with
a half-sine force pulse 24 ms long (a soft tip). The state is advanced
exactly (matrix exponential of the augmented system, the force held over
1/40 of a sample) and sampled at 125 Hz, with 1 % uniform noise: the
method of `impact_test_csv` in tests/cli.rs, shorter and slower so that
the file is small. The rig's modes (`rigscope identify` prints them):
6.150 Hz with damping ratio 0.035, and 14.61 Hz with 0.241, too damped
for the half-power method on two hits.
"""
import sys

import numpy as np
from scipy.linalg import expm

m1, m2, k1, k2, c1, c2 = 3.99, 1.59, 9188.0, 8666.0, 12.0, 50.0
A = np.array([
    [0, 0, 1, 0],
    [0, 0, 0, 1],
    [-(k1 + k2) / m1, k2 / m1, -(c1 + c2) / m1, c2 / m1],
    [k2 / m2, -k2 / m2, c2 / m2, -c2 / m2],
])
rate, every = 125.0, 40
h = 1.0 / (rate * every)
aug = np.zeros((5, 5))
aug[:4, :4] = A * h
aug[3, 4] = h / m2
e = expm(aug)
phi, gamma = e[:4, :4], e[:4, 4]
width, spacing, strength = 0.024, 10.0, [100.0, 70.0]


def force(t):
    i = np.floor((t - 1.0) / spacing)
    s = t - 1.0 - i * spacing
    if i < 0 or i >= len(strength) or s >= width:
        return 0.0
    return strength[int(i)] * np.sin(np.pi * s / width)


x = np.zeros(4)
rows = []
for k in range(int(21 * rate)):
    t = k / rate
    f = force(t)
    a1 = (-(k1 + k2) * x[0] + k2 * x[1] - (c1 + c2) * x[2] + c2 * x[3]) / m1
    a2 = (k2 * x[0] - k2 * x[1] + c2 * x[2] - c2 * x[3] + f) / m2
    rows.append((t, f, a1, a2))
    for j in range(every):
        x = phi @ x + gamma * force(t + (j + 0.5) * h)
rows = np.array(rows)
rng = np.random.default_rng(11)
peaks = np.abs(rows[:, 1:]).max(axis=0)
noisy = rows[:, 1:] + 0.01 * np.sqrt(3) * peaks * rng.uniform(-1, 1, rows[:, 1:].shape)
with open(sys.argv[1], "w") as out:
    out.write("t_s,f_hammer,a_bottom,a_top\n")
    for t, row in zip(rows[:, 0], noisy):
        out.write(f"{t:.3f},{row[0]:.4g},{row[1]:.4g},{row[2]:.4g}\n")
