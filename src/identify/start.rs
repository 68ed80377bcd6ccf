//! Starting values of a 2-DOF (quarter-car) rig from the non-parametric
//! estimates and the known masses.
//!
//! Stiffness (thesis eq 3.8 generalised to two coupled masses): with
//! `K = k1 S1 + k2 S2` (`S1 = e1 e1^T`, wheel to ground; `S2 = s s^T`, the
//! strut `s = e2 - e1`) the undamped eigenvalues `w1^2, w2^2` of
//! `(K, M)` satisfy `w1^2 + w2^2 = tr(M^-1 K) = a k1 + b k2` and
//! `w1^2 w2^2 = det K / det M = k1 k2 / det M`, so
//! `b k2^2 - (w1^2 + w2^2) k2 + a det(M) w1^2 w2^2 = 0`: two roots, two
//! candidate (k1, k2) pairs (a soft tyre or a soft strut), both kept for
//! the fit to choose. The measured peaks stand in for the undamped
//! frequencies (a few per cent off for a well-damped mode; the fit
//! corrects that).
//!
//! Damping (eq 3.9 per mode): with mass-normalised modes `phi_i`,
//! `2 zeta_i w_i = phi_i^T C phi_i = c1 (phi_i^T S1 phi_i) + c2
//! (phi_i^T S2 phi_i) + phi_i^T C_fixed phi_i` (proportional-damping
//! approximation), `zeta_i = eta_i / 2` from the half-power bandwidth;
//! `C_fixed` holds the drive's own damping and the electrical damping
//! `G^2 / (R_e + R)` of the coil across the strut. Two equations, two
//! unknowns.
//!
//! Transducer gain: with relative motion measured, `V = R i` and
//! `(R_e + R + j w L_e) i = G v_rel` give
//! `G = |V / v_rel| |R_e + R + j w L_e| / R`; otherwise the model's voltage
//! FRF is scaled to the measured one (it is nearly proportional to G while
//! the electrical damping is small), three times. Owns these formulas; it
//! must not fit.

use super::nonparam::{C64, FrfEstimate, ModalPeak, peaks};
use super::params::ParamSpace;
use crate::model::{Model, frf};
use crate::rig::{Layout, Rig};
use nalgebra::{DMatrix, Matrix2};
use std::f64::consts::PI;

/// A measured FRF (displacement-based: output per metre of base motion)
/// and what it measures.
pub struct ChannelFrf<'a> {
    pub quantity: &'a str,
    pub output: usize,
    pub frf: &'a FrfEstimate,
}

/// Candidate starting values (in `space.keys` order) and what was read
/// off the data.
#[derive(Clone, Debug, Default)]
pub struct Start {
    pub candidates: Vec<Vec<f64>>,
    pub peaks: Vec<ModalPeak>,
    pub notes: Vec<String>,
}

const KEYS: [&str; 5] = [
    "model.k1_n_per_m",
    "model.k2_n_per_m",
    "model.c1_ns_per_m",
    "model.c2_ns_per_m",
    "harvester.bl_tm",
];

/// Starting candidates for a quarter car; empty when the data show fewer
/// than two resonances or the rig is not a 2-DOF layout.
pub fn start_values(space: &ParamSpace, channels: &[ChannelFrf]) -> Start {
    let mut start = Start::default();
    if space.stage().is_some() {
        // One resonance, three keys: the fit starts from the rig and the
        // pre-fit's restarts around it.
        return start;
    }
    let Ok(model) = Model::from_rig(space.base()) else {
        return start;
    };
    if model.mechanics.dof() != 2 || model.mechanics.transducers.len() != 1 {
        return start;
    }
    let Some(two) = two_resonances(channels) else {
        start
            .notes
            .push("fewer than two resonances in the measured FRFs: starting from the rig".into());
        return start;
    };
    start.peaks = two.clone();
    let mass = &model.mechanics.mass;
    for (k1, k2) in stiffness_roots(mass, two[0].freq_hz, two[1].freq_hz) {
        let mut values = named_values(space);
        set(&mut values, "model.k1_n_per_m", k1);
        set(&mut values, "model.k2_n_per_m", k2);
        let gain_per_bl = gain_per_bl(&model, space.base());
        let mut bl = values[4].unwrap_or(bl_tm(space.base()));
        if let Some(g) = gain_from_relative_motion(&model, channels) {
            bl = g / gain_per_bl;
        }
        for _ in 0..3 {
            let (c1, c2) = damping(&model, space.base(), k1, k2, &two, bl * gain_per_bl);
            set(&mut values, "model.c1_ns_per_m", c1);
            set(&mut values, "model.c2_ns_per_m", c2);
            if gain_from_relative_motion(&model, channels).is_some() {
                break;
            }
            match scale_by_voltage(space, &values, bl, channels) {
                Some(b) => bl = b,
                None => break,
            }
        }
        set(&mut values, "harvester.bl_tm", bl);
        if let Some(v) = in_key_order(space, &values) {
            start.candidates.push(v);
        }
    }
    start
}

/// The default keys' values: the rig's, `None` where not fitted.
fn named_values(space: &ParamSpace) -> Vec<Option<f64>> {
    KEYS.iter().map(|k| space.base().value(k)).collect()
}

fn set(values: &mut [Option<f64>], key: &str, v: f64) {
    if let Some(i) = KEYS.iter().position(|k| *k == key) {
        values[i] = Some(v);
    }
}

/// Values in `space.keys` order: the estimate for a default key, the rig's
/// value for any other.
fn in_key_order(space: &ParamSpace, values: &[Option<f64>]) -> Option<Vec<f64>> {
    let base = space.initial();
    let out: Vec<f64> = space
        .keys
        .iter()
        .zip(base)
        .map(|(key, b)| match KEYS.iter().position(|k| k == key) {
            Some(i) => values[i].unwrap_or(b),
            None => b,
        })
        .collect();
    out.iter().all(|v| v.is_finite() && *v > 0.0).then_some(out)
}

/// The two largest peaks of the first channel (voltage, relative motion,
/// then accelerations) that shows at least two.
fn two_resonances(channels: &[ChannelFrf]) -> Option<Vec<ModalPeak>> {
    let order = [
        "voltage",
        "relative_velocity",
        "relative_displacement",
        "top_acceleration",
    ];
    let mut sorted: Vec<&ChannelFrf> = channels.iter().collect();
    sorted.sort_by_key(|c| {
        order
            .iter()
            .position(|q| *q == c.quantity)
            .unwrap_or(order.len())
    });
    for c in sorted {
        let nyquist = c.frf.freq_hz.last().copied().unwrap_or(0.0);
        let mut found = peaks(c.frf, 0.3, 0.45 * nyquist, 0.8);
        if found.len() < 2 {
            continue;
        }
        found.sort_by(|a, b| b.magnitude.total_cmp(&a.magnitude));
        found.truncate(2);
        found.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
        return Some(found);
    }
    None
}

/// Both (k1, k2) pairs whose undamped frequencies with `mass` are f1, f2.
fn stiffness_roots(mass: &DMatrix<f64>, f1: f64, f2: f64) -> Vec<(f64, f64)> {
    let Some(m_inv) = mass.clone().try_inverse() else {
        return Vec::new();
    };
    let (w1, w2) = ((2.0 * PI * f1).powi(2), (2.0 * PI * f2).powi(2));
    let (s1, s2) = basis();
    let a = (&m_inv * &s1).trace();
    let b = (&m_inv * &s2).trace();
    let (sum, product) = (w1 + w2, w1 * w2 * mass.determinant());
    let disc = sum * sum - 4.0 * b * a * product;
    let roots = if disc > 0.0 {
        vec![
            (sum - disc.sqrt()) / (2.0 * b),
            (sum + disc.sqrt()) / (2.0 * b),
        ]
    } else {
        vec![sum / (2.0 * b)]
    };
    roots
        .into_iter()
        .map(|k2| ((sum - b * k2) / a, k2))
        .filter(|(k1, k2)| *k1 > 0.0 && *k2 > 0.0)
        .collect()
}

/// `S1 = e1 e1^T` (tyre) and `S2 = s s^T` (strut) over `q = [x1, x2]`.
fn basis() -> (DMatrix<f64>, DMatrix<f64>) {
    let s1 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let s2 = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, -1.0, 1.0]);
    (s1, s2)
}

/// Transducer gain G per unit `bl_tm` (the drive's ratio, eq 4.33).
fn gain_per_bl(model: &Model, rig: &Rig) -> f64 {
    model.mechanics.transducers[0].gain_v_s_per_m / bl_tm(rig)
}

/// The rig's `harvester.bl_tm` (NaN for a rig without a model, which
/// never gets this far: its model does not build).
fn bl_tm(rig: &Rig) -> f64 {
    rig.model.as_ref().map_or(f64::NAN, |m| m.harvester.bl_tm)
}

/// c1, c2 from the two peaks' loss factors (module docs).
fn damping(model: &Model, rig: &Rig, k1: f64, k2: f64, two: &[ModalPeak], gain: f64) -> (f64, f64) {
    let mech = &model.mechanics;
    let t = &mech.transducers[0];
    let (s1, s2) = basis();
    let k = &s1 * k1 + &s2 * k2;
    let corner_c = match rig_corner(rig) {
        Some((c1, c2)) => &s1 * c1 + &s2 * c2,
        None => DMatrix::zeros(2, 2),
    };
    let c_fixed = &mech.damping - corner_c + &s2 * (gain * gain / t.circuit_resistance_ohm());
    let Some(chol) = mech.mass.clone().cholesky() else {
        return (f64::NAN, f64::NAN);
    };
    let Some(l_inv) = chol.l().try_inverse() else {
        return (f64::NAN, f64::NAN);
    };
    let sym = &l_inv * &k * l_inv.transpose();
    let eig = ((&sym + sym.transpose()) * 0.5).symmetric_eigen();
    let mut order: Vec<usize> = (0..2).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut lhs = Matrix2::zeros();
    let mut rhs = nalgebra::Vector2::zeros();
    for (row, (&i, peak)) in order.iter().zip(two).enumerate() {
        let phi = l_inv.transpose() * eig.eigenvectors.column(i);
        let w = eig.eigenvalues[i].max(0.0).sqrt();
        let zeta = if peak.damping_ratio.is_finite() {
            peak.damping_ratio
        } else {
            0.05
        };
        lhs[(row, 0)] = (phi.transpose() * &s1 * &phi)[0];
        lhs[(row, 1)] = (phi.transpose() * &s2 * &phi)[0];
        rhs[row] = 2.0 * zeta * w - (phi.transpose() * &c_fixed * &phi)[0];
    }
    let floor = |c: f64, kk: f64, m: f64| c.max(1e-3 * (kk * m).sqrt());
    let (m1, m2) = (mech.mass[(0, 0)], mech.mass[(1, 1)]);
    match lhs.try_inverse() {
        Some(inv) => {
            let c = inv * rhs;
            (floor(c[0], k1, m1), floor(c[1], k2, m2))
        }
        None => (floor(0.0, k1, m1), floor(0.0, k2, m2)),
    }
}

/// The rig's own c1, c2 (subtracted from the assembled damping to leave
/// the drive's fixed part).
fn rig_corner(rig: &Rig) -> Option<(f64, f64)> {
    match rig.model.as_ref().map(|m| &m.layout) {
        Some(Layout::QuarterCar { corner, .. }) => Some((corner.c1_ns_per_m, corner.c2_ns_per_m)),
        _ => None,
    }
}

/// The median of `G = |V / v_rel| |R_e + R + j w L| / R` over coherent bins,
/// when relative motion is measured.
fn gain_from_relative_motion(model: &Model, channels: &[ChannelFrf]) -> Option<f64> {
    let find = |q: &str| channels.iter().find(|c| c.quantity == q);
    let voltage = find("voltage")?;
    let t = &model.mechanics.transducers[0];
    let rel: Box<dyn Fn(usize) -> Option<(C64, f64)>> = if let Some(rv) = find("relative_velocity")
    {
        Box::new(move |k| Some((rv.frf.h[k], rv.frf.coherence[k])))
    } else if let Some(rd) = find("relative_displacement") {
        Box::new(move |k| {
            let jw = C64::new(0.0, 2.0 * PI * rd.frf.freq_hz[k]);
            Some((rd.frf.h[k] * jw, rd.frf.coherence[k]))
        })
    } else {
        let (top, bot) = (find("top_acceleration")?, find("bottom_acceleration")?);
        Box::new(move |k| {
            let jw = C64::new(0.0, 2.0 * PI * top.frf.freq_hz[k]);
            let coh = top.frf.coherence[k].min(bot.frf.coherence[k]);
            Some(((top.frf.h[k] - bot.frf.h[k]) / jw, coh))
        })
    };
    let mut gains = Vec::new();
    for k in 1..voltage.frf.freq_hz.len() {
        let (vr, coh) = rel(k)?;
        if voltage.frf.coherence[k].min(coh) < 0.9 || vr.norm() == 0.0 {
            continue;
        }
        let w = 2.0 * PI * voltage.frf.freq_hz[k];
        let z = C64::new(t.circuit_resistance_ohm(), w * t.coil_inductance_h);
        gains.push((voltage.frf.h[k] / vr).norm() * z.norm() / t.load_resistance_ohm);
    }
    median(gains)
}

/// `bl` scaled by the median ratio of measured to modelled voltage FRF.
fn scale_by_voltage(
    space: &ParamSpace,
    values: &[Option<f64>],
    bl: f64,
    channels: &[ChannelFrf],
) -> Option<f64> {
    let voltage = channels.iter().find(|c| c.quantity == "voltage")?;
    let mut v = values.to_vec();
    set(&mut v, "harvester.bl_tm", bl);
    let mut rig = space.base().clone();
    for (key, val) in KEYS.iter().zip(&v) {
        if let Some(val) = val {
            rig = rig.with_value(key, *val).ok()?;
        }
    }
    let model = Model::from_rig(&rig).ok()?;
    let pattern = frf::InputPattern::Single(0);
    let ratios: Vec<f64> = (1..voltage.frf.freq_hz.len())
        .filter(|&k| voltage.frf.coherence[k] >= 0.9)
        .step_by(4)
        .map(|k| {
            let modelled = frf::response(&model.ss, &pattern, voltage.frf.freq_hz[k]);
            voltage.frf.h[k].norm() / modelled[voltage.output].norm()
        })
        .filter(|r| r.is_finite())
        .collect();
    median(ratios).map(|r| bl * r)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}
