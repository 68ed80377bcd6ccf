#!/usr/bin/env python3
"""Cross-check `rigscope identify` against an independent SciPy fit.

The same recording and the same deliberately wrong starting rig go to both:

* rigscope: `rigscope identify REC --rig RIG --set ... --format json`, timed
  (wall clock and the child's CPU time);
* this script: the 2-DOF shaker rig with its electromagnetic harvester
  written out here from the equations of motion (nothing of rigscope's is
  imported or called), simulated exactly for an input that is linear
  between samples (`scipy.signal.cont2discrete(method='foh')`, checked
  against `scipy.signal.lsim`), fitted with `scipy.optimize.least_squares`.

It exits 0 when every SciPy estimate lies inside rigscope's 95 % interval,
1 when one does not, 2 when the check could not be made (missing package,
unreadable file, rigscope failing, a rig this model does not cover).

The model (quarter-car layout, direct drive). Coordinates x1 (bottom mass
m1, on the shaker through k1, c1), x2 (top mass m2, on x1 through k2, c2
and the harvester), base displacement u, coil current i:

    m1 x1'' = -k1 (x1 - u) - c1 (x1' - u') + k2 (x2 - x1) + c2 (x2' - x1') + Bl i
    m2 x2'' = -k2 (x2 - x1) - c2 (x2' - x1') - Bl i
    L i'    =  Bl (x2' - x1') - (R_coil + R_load) i

(the coil force opposes the relative velocity whose EMF drives the current,
so the harvester only takes energy out). Outputs: the load voltage
R_load i, a_top = x2'', a_bottom = x1''. The base velocity u' would be a
second input; the state w1 = x1' - (c1/m1) u removes it from the state
equation (m1 w1' = m1 x1'' - c1 u' has no u' left), so the state
z = [x1, x2, w1, x2', i] is driven by u alone and a piecewise linear u is
integrated exactly by a first-order hold. Only a_bottom keeps a term in u':
x1'' = w1' + (c1/m1) u'.

Simulation: a first-order hold at the 1 kHz data rate would see the linear
interpolant of the samples, whose spectrum is the signal's times
sinc^2(w h / 2) (a 6.5e-4 gain error at the 14 Hz mode, more than the
intervals here allow). So the input is the quintic interpolating spline
through the measured base displacement (`scipy.interpolate.
make_interp_spline`, k=5: 2e-8 of the amplitude at 40 Hz), sampled
`--upsample` times finer than the record; the model is discretised there
with cont2discrete(method='foh') and run in its modal coordinates (the
fine steps between two records summed as one matrix product, then one
`scipy.signal.lfilter` recursion per eigenvalue at the record rate), and the
outputs are taken at the recorded samples. u' for a_bottom is the spline's
derivative. (A band-limited interpolation with `resample_poly`'s default
Kaiser filter was tried first: its 7e-4 passband error alone moved c1, c2
and k2 by 4 to 11 of rigscope's standard errors.)

Unknown initial state: the free response C Phi^k z0 is linear in z0, so
inside every residual evaluation z0 is the weighted least-squares solution
(`numpy.linalg.lstsq`) and the residual is what is left.

Weighting and fit: the five parameters are fitted as logarithms
(`least_squares`, trust-region reflective, 2-point Jacobian). A first fit
weights each channel by 1 / its RMS; its per-channel residual RMS is that
channel's noise level, and the final fit (from the first one's optimum)
weights by 1 / noise level, as rigscope does. Standard errors come from
s^2 (J^T J)^-1 at the optimum, for the side-by-side table.

    .ci/crosscheck          # sets up the venv, builds rigscope, runs this
    python3 .ci/identify_crosscheck.py --bin target/release/rigscope
"""

import argparse
import copy
import json
import resource
import subprocess
import sys
import time

EXIT_DISAGREE = 1
EXIT_ERROR = 2

# The README's identification example (and tests/cli.rs): Bl, k2, c2 and c1
# off by factors of 2.7, 0.4, 2.8 and 0.4; k1 left at the rig's value.
README_SETS = [
    "harvester.bl_tm=7.5",
    "model.k2_n_per_m=3500",
    "model.c2_ns_per_m=140",
    "model.c1_ns_per_m=5",
]

# JSON name in rigscope's output -> dotted rig key.
KEYS = {
    "bl_tm": "harvester.bl_tm",
    "c1_ns_per_m": "model.c1_ns_per_m",
    "c2_ns_per_m": "model.c2_ns_per_m",
    "k1_n_per_m": "model.k1_n_per_m",
    "k2_n_per_m": "model.k2_n_per_m",
}
NAMES = list(KEYS)

# Recorded quantity -> model output row.
OUTPUTS = ["voltage", "top_acceleration", "bottom_acceleration"]


class CheckError(Exception):
    """The cross-check could not be made (not a disagreement)."""


def die(message):
    print(f"identify_crosscheck: error: {message}", file=sys.stderr)
    sys.exit(EXIT_ERROR)


try:
    import numpy as np
    import scipy
    from scipy import interpolate, linalg, optimize, signal
    import tomllib
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
except ImportError as e:  # pragma: no cover - environment problem
    die(f"{e}; install numpy, scipy, mcap and mcap-protobuf-support "
        "(.ci/crosscheck pins them)")


# --------------------------------------------------------------------------
# Inputs: the recording and the rig


def read_recording(path):
    """Base displacement, outputs by quantity, rate and the attached rig."""
    try:
        f = open(path, "rb")
    except OSError as e:
        raise CheckError(f"cannot open the recording {path}: {e.strerror}")
    with f:
        try:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
            attached = {a.name: a.data for a in reader.iter_attachments()}
            blocks = {}
            for schema, channel, _msg, d in reader.iter_decoded_messages():
                if schema.name != "rigscope.SampleBlock":
                    continue
                blocks.setdefault(channel.topic, []).append(
                    (d.first_seq, np.asarray(d.t_ns, dtype=np.int64),
                     np.asarray(d.values, dtype=float), d.n_channels))
        except Exception as e:  # the mcap packages raise many kinds
            raise CheckError(f"{path} does not decode as a rigscope MCAP "
                             f"recording: {type(e).__name__}: {e}")
    try:
        groups = json.loads(meta["rigscope.channels"]["groups"])
    except (KeyError, ValueError) as e:
        raise CheckError(f"{path}: no readable rigscope.channels metadata ({e})")
    for g in groups:
        quantities = [c["quantity"] for c in g["channels"]]
        if "base_displacement" not in quantities:
            continue
        topic = "/rigscope/" + g["name"]
        parts = sorted(blocks.get(topic, []), key=lambda b: b[0])
        if not parts:
            raise CheckError(f"{path}: group {g['name']} has no samples")
        n = parts[0][3]
        if n != len(quantities):
            raise CheckError(f"{topic}: blocks have {n} channels, metadata {len(quantities)}")
        t = np.concatenate([p[1] for p in parts])
        values = np.concatenate([p[2] for p in parts]).reshape(-1, n)
        steps = np.diff(t)
        if len(t) < 100 or steps.min() <= 0:
            raise CheckError(f"{topic}: {len(t)} samples, timestamps not increasing")
        if steps.max() > 1.5 * np.median(steps):
            raise CheckError(f"{topic}: the record has gaps; this check wants one segment")
        outputs = {}
        for q in OUTPUTS:
            if q in quantities:
                outputs[q] = values[:, quantities.index(q)].copy()
        if not outputs:
            raise CheckError(f"{topic}: none of {', '.join(OUTPUTS)} recorded")
        u = values[:, quantities.index("base_displacement")].copy()
        for name, col in [("base_displacement", u)] + list(outputs.items()):
            if not np.all(np.isfinite(col)):
                raise CheckError(f"{topic}: channel {name} has non-finite samples")
        truth = None
        if "rig.toml" in attached:
            truth = tomllib.loads(attached["rig.toml"].decode())
        return {
            "u": u,
            "outputs": outputs,
            "rate_hz": 1e9 / float(np.median(steps)),
            "duration_s": (t[-1] - t[0]) * 1e-9,
            "truth": truth,
            "names": {q: g["channels"][quantities.index(q)]["name"] for q in outputs},
        }
    raise CheckError(f"{path}: no channel group with a base_displacement channel")


def read_rig(path, sets):
    try:
        with open(path, "rb") as f:
            rig = tomllib.load(f)
    except OSError as e:
        raise CheckError(f"cannot open the rig {path}: {e.strerror}")
    except tomllib.TOMLDecodeError as e:
        raise CheckError(f"{path}: {e}")
    rig = copy.deepcopy(rig)
    for s in sets:
        key, sep, value = s.partition("=")
        table, dot, name = key.partition(".")
        if not sep or not dot:
            raise CheckError(f"--set {s}: expected table.key=value")
        try:
            number = float(value)
        except ValueError:
            raise CheckError(f"--set {s}: {value!r} is not a number")
        if name not in rig.get(table, {}):
            raise CheckError(f"--set {s}: {path} has no key {key}")
        rig[table][name] = number
    return rig


class Rig:
    """The numbers of a quarter-car, direct-drive rig file."""

    def __init__(self, doc, origin):
        m = doc.get("model", {})
        if m.get("layout") != "quarter-car" or m.get("drive", "direct") != "direct":
            raise CheckError(f"{origin}: layout {m.get('layout')!r}, drive {m.get('drive')!r}: "
                             "this check models the quarter-car layout with the direct drive only")
        h, d = doc.get("harvester", {}), doc.get("drive", {})
        try:
            self.m1 = float(m["m1_kg"]) + float(d.get("magnet_mass_kg", 0.0))
            self.m2 = float(m["m2_kg"]) + float(d.get("coil_mass_kg", 0.0))
            self.c_mech = float(d.get("mechanical_damping_ns_per_m", 0.0))
            self.values = {
                "bl_tm": float(h["bl_tm"]),
                "c1_ns_per_m": float(m["c1_ns_per_m"]),
                "c2_ns_per_m": float(m["c2_ns_per_m"]),
                "k1_n_per_m": float(m["k1_n_per_m"]),
                "k2_n_per_m": float(m["k2_n_per_m"]),
            }
            self.L = float(h["coil_inductance_h"])
            self.r_coil = float(h["coil_resistance_ohm"])
            self.r_load = float(h["load_resistance_ohm"])
        except KeyError as e:
            raise CheckError(f"{origin}: missing key {e}")
        if self.L <= 0:
            raise CheckError(f"{origin}: coil_inductance_h must be positive here (the current is a state)")
        bad = [k for k, v in self.values.items() if not v > 0]
        if bad:
            raise CheckError(f"{origin}: {', '.join(bad)} must be positive to be fitted in logarithms")


# --------------------------------------------------------------------------
# The model


def state_space(rig, p):
    """(A, B, C, D, D1) for state [x1, x2, w1, x2', i], input u, outputs
    [voltage, a_top, a_bottom]; D1 multiplies u'."""
    bl, c1, k1, k2 = p["bl_tm"], p["c1_ns_per_m"], p["k1_n_per_m"], p["k2_n_per_m"]
    c2 = p["c2_ns_per_m"] + rig.c_mech
    m1, m2, L, r = rig.m1, rig.m2, rig.L, rig.r_coil + rig.r_load
    e = c1 / m1  # x1' = w1 + e u
    A = np.zeros((5, 5))
    B = np.zeros((5, 1))
    # x1' = w1 + e u; x2' = v2
    A[0, 2] = 1.0
    B[0, 0] = e
    A[1, 3] = 1.0
    # Relative velocity x2' - x1' = v2 - w1 - e u.
    rel = np.array([0.0, 0.0, -1.0, 1.0, 0.0])
    rel_u = -e
    # m1 w1' = -k1 x1 + k1 u - c1 (w1 + e u) + k2 (x2 - x1) + c2 rel + bl i
    row = np.array([-k1 - k2, k2, -c1, 0.0, bl]) + c2 * rel
    A[2] = row / m1
    B[2, 0] = (k1 - c1 * e + c2 * rel_u) / m1
    # m2 v2' = -k2 (x2 - x1) - c2 rel - bl i
    row = np.array([k2, -k2, 0.0, 0.0, -bl]) - c2 * rel
    A[3] = row / m2
    B[3, 0] = (-c2 * rel_u) / m2
    # L i' = bl rel - r i
    A[4] = (bl * rel + np.array([0, 0, 0, 0, -r])) / L
    B[4, 0] = bl * rel_u / L
    C = np.zeros((3, 5))
    D = np.zeros((3, 1))
    D1 = np.zeros((3, 1))
    C[0, 4] = rig.r_load
    C[1], D[1] = A[3], B[3]
    C[2], D[2] = A[2], B[2]
    D1[2, 0] = e  # x1'' = w1' + e u'
    return A, B, C, D, D1


class Problem:
    """The weighted time-domain residual of the fit."""

    def __init__(self, rig, rec, upsample):
        self.rig = rig
        self.fs = rec["rate_hz"]
        self.up = upsample
        self.quantities = list(rec["outputs"])
        self.rows = [OUTPUTS.index(q) for q in self.quantities]
        self.y = np.stack([rec["outputs"][q] for q in self.quantities])  # (p, N)
        self.N = self.y.shape[1]
        t = np.arange(self.N) / self.fs
        spline = interpolate.make_interp_spline(t, rec["u"], k=5)
        fine_t = np.arange((self.N - 1) * upsample + 1) / (self.fs * upsample)
        self.u_fine = spline(fine_t)
        self.u_at = self.u_fine[::upsample]
        self.du_at = spline.derivative()(t)
        self.dt = 1.0 / (self.fs * upsample)
        self.weights = np.ones(len(self.rows))
        self.evaluations = 0

    def params(self, theta):
        return dict(zip(NAMES, np.exp(theta)))

    def discrete(self, p):
        A, B, C, D, D1 = state_space(self.rig, p)
        C, D, D1 = C[self.rows], D[self.rows], D1[self.rows]
        Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), self.dt, method="foh")
        return Ad, Bd, Cd, Dd, D1

    def simulate(self, p, u_fine=None, samples=None):
        """Forced response (zero initial state, in the hold's own state
        coordinates) at the recorded samples, and a basis of the free
        responses C Phi^k x0 there (outputs, samples, states). `u_fine`:
        another fine-grid input (for the lsim check; no u' term then)."""
        Ad, Bd, Cd, Dd, D1 = self.discrete(p)
        lam, V = linalg.eig(Ad)
        g = linalg.solve(V, Bd[:, 0])
        # Ad is real: its eigenvalues are real or come in conjugate pairs
        # (LAPACK returns them exactly conjugate), and so do the modal
        # responses. One of each pair (doubled) and the real ones suffice.
        pair = lam.imag > 0
        single = lam.imag == 0
        if 2 * pair.sum() + single.sum() != len(lam):
            raise CheckError(f"unexpected eigenvalues of the discrete model: {lam}")
        keep = pair | single
        lam, cv, g = lam[keep], (Cd @ V)[:, keep], g[keep]
        factor = np.where(lam.imag > 0, 2.0, 1.0)
        n = self.N if samples is None else samples
        up = self.up
        u = (self.u_fine if u_fine is None else u_fine)[:(n - 1) * up + 1]
        # Modal coordinates z = V^-1 x: z[m+1] = lam z[m] + g u[m] on the
        # fine grid. Over the `up` fine steps between two recorded samples
        # that is z[k+1] = lam^up z[k] + g sum_i lam^(up-1-i) u[k up + i]:
        # the sums for every mode at once as one matrix product, then one
        # first-order recursion per mode at the recorded rate.
        blocks = u[:(n - 1) * up].reshape(n - 1, up)
        w = lam[None, :] ** np.arange(up - 1, -1, -1)[:, None]  # (up, modes)
        v = (blocks @ w.real + 1j * (blocks @ w.imag)) * g[None, :]
        v = np.vstack([v, np.zeros((1, len(lam)))])
        lam_up = lam ** up
        forced = Dd @ u[None, ::up]
        if u_fine is None:
            forced += D1 @ self.du_at[None, :]
        for j in range(len(lam)):
            z = signal.lfilter([0.0, 1.0], [1.0, -lam_up[j]], v[:, j])
            forced += factor[j] * (cv[:, j:j + 1] * z[None, :]).real
        # Free responses: Re and Im of cv_j lam_j^(up k) for a pair, the
        # real one for a real mode; together they span C Phi^k x0.
        powers = np.exp(np.arange(n)[None, :] * np.log(lam_up)[:, None])  # (modes, n)
        cols = []
        for j in range(len(lam)):
            resp = cv[:, j:j + 1] * powers[j][None, :]
            cols.append(resp.real)
            if lam[j].imag > 0:
                cols.append(resp.imag)
        basis = np.stack(cols, axis=2)
        return forced, basis

    def residual_parts(self, theta):
        """Weighted residual after the best initial state, and the
        unweighted per-channel residuals."""
        self.evaluations += 1
        forced, basis = self.simulate(self.params(theta))
        w = self.weights[:, None]
        r = (w * (self.y - forced)).ravel()
        O = (w[:, :, None] * basis).reshape(-1, basis.shape[2])
        scale = np.linalg.norm(O, axis=0)
        scale[scale == 0] = 1.0
        x0, *_ = linalg.lstsq(O / scale, r, lapack_driver="gelsy", check_finite=False)
        r = r - (O / scale) @ x0
        return r, (r.reshape(self.y.shape) / w)

    def residual(self, theta):
        r, _ = self.residual_parts(theta)
        if not np.all(np.isfinite(r)):
            return np.full_like(r, 1e10)
        return r


def check_against_lsim(problem, p, seconds=1.0):
    """The modal recursion must reproduce scipy.signal.lsim's first-order
    hold on the fine grid (the first `seconds` of the record)."""
    A, B, C, D, D1 = state_space(problem.rig, p)
    C, D = C[problem.rows], D[problem.rows]
    samples = int(seconds * problem.fs) + 1
    n = (samples - 1) * problem.up + 1
    # Starting from rest at zero input, both start from the same state
    # whatever coordinates the hold uses.
    u = problem.u_fine[:n] - problem.u_fine[0]
    t = np.arange(n) * problem.dt
    _, y_lsim, _ = signal.lsim((A, B, C, D), u, t, interp=True)
    y_lsim = np.atleast_2d(y_lsim.T)[:, ::problem.up]
    mine, _ = problem.simulate(p, u_fine=u, samples=samples)
    err = np.abs(mine - y_lsim).max(axis=1) / np.abs(y_lsim).max(axis=1)
    if not np.all(err < 1e-8):
        raise CheckError(f"the modal simulation disagrees with scipy.signal.lsim "
                         f"(relative error {err.max():.2e})")
    return err.max()


def fit(problem, start, verbose):
    """Two passes as rigscope: 1/RMS weights, then 1/noise-level weights."""
    theta0 = np.log([start[n] for n in NAMES])
    rms = np.sqrt(np.mean(problem.y ** 2, axis=1))
    problem.weights = 1.0 / rms
    opts = dict(method="trf", x_scale=1.0, xtol=1e-10, ftol=1e-12, gtol=1e-12,
                max_nfev=200, verbose=0)
    first = optimize.least_squares(problem.residual, theta0, **opts)
    _, raw = problem.residual_parts(first.x)
    noise = np.sqrt(np.mean(raw ** 2, axis=1))
    problem.weights = 1.0 / noise
    final = optimize.least_squares(problem.residual, first.x, **opts)
    if verbose:
        print(f"  scipy pass 1: {first.nfev} evaluations, status {first.status} ({first.message})")
        print(f"  scipy pass 2: {final.nfev} evaluations, status {final.status} ({final.message})")
    r, raw = problem.residual_parts(final.x)
    n_states = 5
    dof = r.size - len(NAMES) - n_states
    s2 = float(r @ r) / dof
    J = final.jac
    cov = s2 * np.linalg.inv(J.T @ J)
    sd = np.sqrt(np.diag(cov))
    values = np.exp(final.x)
    return {
        "values": dict(zip(NAMES, values)),
        "std": dict(zip(NAMES, values * sd)),
        "noise": dict(zip(problem.quantities, noise)),
        "nrmse": dict(zip(problem.quantities,
                          np.sqrt(np.mean(raw ** 2, axis=1)) / rms)),
        "s2": s2,
        "success": bool(first.success and final.success),
        "passes": (first, final),
    }


# --------------------------------------------------------------------------
# rigscope


def run_rigscope(binary, recording, rig_path, sets):
    cmd = [binary, "identify", recording, "--rig", rig_path, "--format", "json"]
    for s in sets:
        cmd += ["--set", s]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except FileNotFoundError:
        raise CheckError(f"no rigscope binary at {binary} (build it: cargo build --release --locked)")
    except PermissionError:
        raise CheckError(f"{binary} is not executable")
    except subprocess.TimeoutExpired:
        raise CheckError(f"{' '.join(cmd)} took more than 600 s")
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if out.returncode != 0:
        raise CheckError(f"{' '.join(cmd)} exited {out.returncode}:\n{out.stderr.strip()}")
    try:
        result = json.loads(out.stdout)
        params = result["parameters"]
        for n in NAMES:
            p = params[n]
            float(p["value"]), float(p["std"]), [float(x) for x in p["ci95"]], float(p["initial"])
    except (ValueError, KeyError, TypeError) as e:
        raise CheckError(f"rigscope's JSON lacks what this check reads ({type(e).__name__}: {e}):\n"
                         f"{out.stdout[:2000]}")
    return result, wall, cpu, cmd


# --------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", required=True, help="the rigscope binary")
    ap.add_argument("--recording", default="recordings/shaker-table-3-1.mcap")
    ap.add_argument("--rig", default="rigs/thesis-2dof-halbach.toml")
    ap.add_argument("--set", action="append", dest="sets", metavar="KEY=VALUE",
                    help="start-value overrides, passed to rigscope too "
                         "(default: the README's wrong rig, " + ", ".join(README_SETS) + ")")
    ap.add_argument("--upsample", type=int, default=10,
                    help="band-limited interpolation factor of the input before the hold (default 10)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # in order with stderr in CI logs
    sets = README_SETS if args.sets is None else args.sets
    if args.upsample < 1:
        raise CheckError("--upsample must be at least 1")

    print(f"identify cross-check: numpy {np.__version__}, scipy {scipy.__version__}")
    rec = read_recording(args.recording)
    start_rig = Rig(read_rig(args.rig, sets), f"{args.rig} with {' '.join(sets) or 'no --set'}")
    print(f"  {args.recording}: {rec['u'].size} samples at {rec['rate_hz']:g} Hz "
          f"({rec['duration_s']:.1f} s), outputs "
          + ", ".join(f"{rec['names'][q]} ({q})" for q in rec["outputs"]))
    truth = None
    if rec["truth"] is not None:
        try:
            truth = Rig(rec["truth"], "the recording's rig.toml").values
        except CheckError as e:
            print(f"  (the attached rig.toml is not usable as the truth: {e})")

    # rigscope first (its result does not feed the SciPy fit).
    result, rs_wall, rs_cpu, cmd = run_rigscope(args.bin, args.recording, args.rig, sets)
    rs = result["parameters"]
    for n in NAMES:
        if not np.isclose(rs[n]["initial"], start_rig.values[n], rtol=1e-12):
            raise CheckError(f"rigscope started {n} at {rs[n]['initial']}, this script at "
                             f"{start_rig.values[n]}: not the same starting rig")

    cpu0, wall0 = time.process_time(), time.perf_counter()
    problem = Problem(start_rig, rec, args.upsample)
    sp = fit(problem, start_rig.values, not args.quiet)
    sp_wall, sp_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    lsim_err = check_against_lsim(problem, sp["values"])
    print(f"  modal FOH recursion vs scipy.signal.lsim (first second, fitted values): "
          f"max relative difference {lsim_err:.1e}")

    print()
    print(f"  start: {args.rig} with {' '.join(sets)}")
    hdr = (f"  {'parameter':<12} {'start':>9} {'truth':>9} | {'rigscope':>11} {'std':>9} "
           f"{'95 % interval':>25} | {'scipy':>11} {'std':>9} {'(sp-rs)/std':>11}  inside")
    print(hdr)
    print("  " + "-" * (len(hdr) - 2))
    bad = []
    for n in NAMES:
        r = rs[n]
        lo, hi = r["ci95"]
        v = sp["values"][n]
        inside = lo <= v <= hi
        if not inside:
            bad.append(n)
        t = f"{truth[n]:9.5g}" if truth else f"{'-':>9}"
        print(f"  {n:<12} {r['initial']:9.5g} {t} | {r['value']:11.6g} {r['std']:9.3g} "
              f"[{lo:11.6g}, {hi:11.6g}] | {v:11.6g} {sp['std'][n]:9.3g} "
              f"{(v - r['value']) / r['std']:+11.2f}  {'yes' if inside else 'NO'}")
    if truth:
        print("  relative error vs the truth: "
              + ", ".join(f"{n} rigscope {rs[n]['value'] / truth[n] - 1:+.1e} "
                          f"scipy {sp['values'][n] / truth[n] - 1:+.1e}" for n in NAMES))
    noise_rs = result.get("fit", {}).get("noise", {})
    print("  noise levels (rigscope | scipy): "
          + ", ".join(f"{rec['names'][q]} {noise_rs.get(rec['names'][q], float('nan')):.4g} | "
                      f"{sp['noise'][q]:.4g}" for q in rec["outputs"]))
    fit_rs = result.get("fit", {})
    print(f"  residual variance per unit weight: rigscope {fit_rs.get('residual_variance', float('nan')):.4f}, "
          f"scipy {sp['s2']:.4f}")
    for w in result.get("warnings", []):
        print(f"  rigscope warning: {w}")
    print()
    print(f"  rigscope identify: {rs_wall:7.3f} s wall, {rs_cpu:7.3f} s CPU "
          f"({fit_rs.get('iterations', '?')} LM iterations, the whole process: reading the file, "
          f"pre-fit, fit, uncertainty)")
    print(f"  scipy fit:         {sp_wall:7.3f} s wall, {sp_cpu:7.3f} s CPU "
          f"({problem.evaluations} residual evaluations; fit only, not reading the file)")
    print(f"  speed ratio scipy / rigscope: {sp_wall / rs_wall:.1f}x wall, {sp_cpu / max(rs_cpu, 1e-9):.1f}x CPU")
    if not sp["success"]:
        bad.append("(scipy did not converge)")
    if bad:
        print(f"identify cross-check: DISAGREE: {', '.join(bad)} outside rigscope's 95 % interval")
        return EXIT_DISAGREE
    print("identify cross-check: ok, every SciPy estimate inside rigscope's 95 % interval")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CheckError as e:
        die(str(e))
    except KeyboardInterrupt:
        die("interrupted")
    except Exception as e:  # a bug here, not a finding about rigscope
        import traceback
        traceback.print_exc()
        die(f"internal error of the cross-check itself: {type(e).__name__}: {e}")
