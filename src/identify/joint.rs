//! The joint fit of a half or full car on a four-poster rig: every wheel's
//! base displacement is measured, so the whole vehicle model (body heave,
//! pitch and roll, every wheel, every harvester) is fitted at once to all
//! measured outputs, instead of one corner's suspension stage at a time.
//!
//! The realisation has one input per wheel and is linear, so its forced
//! response is the superposition of each wheel's (`timefit`, `kernel`).
//! A dataset carries the first wheel's base motion as its `input` and the
//! other wheels' as `outputs` of quantity `base_displacement` with their
//! `harvester` (the wheel's corner; harvester `h` drives model input `h`):
//! the fit reads them as inputs, never as outputs ([`input_series`]).
//!
//! The rig shares the strut parameters per axle (`[model.front]`,
//! `[model.rear]`) and one `[harvester]` for all corners, so the default
//! keys are per axle: `harvester.bl_tm`, `model.front.c2_ns_per_m`,
//! `model.front.k2_n_per_m`, `model.rear.c2_ns_per_m`,
//! `model.rear.k2_n_per_m`. The body's heave, pitch and roll modes of a
//! model are its complex eigenvalue pairs whose eigenvector is dominated
//! by a body coordinate ([`body_modes`]).
//!
//! Owns the joint plan and the mode naming; it must not read files. The
//! residual is `timefit`'s.

use super::plan::{FitChannels, FitOutput, OUTPUT_QUANTITIES};
use super::{BaseInput, Dataset, IdentifyError};
use crate::model::Model;
use crate::recording::ChannelGroup;
use crate::rig::{Layout, Rig};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;
use std::f64::consts::PI;

/// The quantity of the other wheels' base motions in a joint dataset.
pub const BASE_QUANTITY: &str = "base_displacement";

/// The keys a joint fit takes by default: per axle (module docs).
pub fn default_keys() -> Vec<String> {
    [
        "harvester.bl_tm",
        "model.front.c2_ns_per_m",
        "model.front.k2_n_per_m",
        "model.rear.c2_ns_per_m",
        "model.rear.k2_n_per_m",
    ]
    .iter()
    .map(|k| k.to_string())
    .collect()
}

/// Wheels (base inputs) of the rig's layout: 2 for a half car, 4 for a
/// full car, else 1.
pub fn wheels(rig: &Rig) -> usize {
    match rig.model.as_ref().map(|m| &m.layout) {
        Some(Layout::HalfCar { .. }) => 2,
        Some(Layout::FullCar { .. }) => 4,
        _ => 1,
    }
}

/// The base motion of each of the model's `count` inputs in `d`: its
/// `input`, then the `base_displacement` output of each further wheel
/// (empty when missing: [`check_inputs`] refuses that first).
pub fn input_series(d: &Dataset, count: usize) -> Vec<&[f64]> {
    let mut out = vec![d.input.as_slice()];
    for h in 1..count {
        let found = d
            .outputs
            .iter()
            .find(|m| m.quantity == BASE_QUANTITY && m.harvester == h);
        out.push(found.map_or(&d.input[..0], |m| m.values.as_slice()));
    }
    out
}

/// Whether `quantity` is a base motion a joint dataset carries as an
/// input (not an output to fit).
pub fn is_input(quantity: &str) -> bool {
    quantity == BASE_QUANTITY || quantity == "base_acceleration"
}

/// Refuse segments that do not carry a base displacement for each of the
/// model's `count` inputs.
pub fn check_inputs(segments: &[Dataset], count: usize) -> Result<(), IdentifyError> {
    for d in segments {
        let series = input_series(d, count);
        let missing: Vec<usize> = (0..count)
            .filter(|&h| series[h].len() != d.input.len() || d.input.is_empty())
            .collect();
        if d.input_kind != BaseInput::Displacement || !missing.is_empty() {
            return Err(IdentifyError::MultipleInputs { inputs: count });
        }
    }
    Ok(())
}

impl FitChannels {
    /// The plan of a joint fit: a half or full car whose every wheel has
    /// a `base_displacement` channel (`harvester = N`) in one group. None
    /// when the rig has one wheel or no wheel's base is measured; an
    /// error naming the wheels without one when only some are, or when
    /// the bases are accelerations.
    pub fn find_joint(rig: &Rig, groups: &[ChannelGroup]) -> Result<Option<FitChannels>, String> {
        let count = wheels(rig);
        if count < 2 {
            return Ok(None);
        }
        let base = |q: &str, h: usize| {
            groups.iter().enumerate().find_map(|(g, grp)| {
                (grp.channels.iter())
                    .position(|c| c.quantity == q && rig.harvester_of(&c.name) == h)
                    .map(|c| (g, c))
            })
        };
        let found: Vec<Option<(usize, usize)>> =
            (0..count).map(|h| base(BASE_QUANTITY, h)).collect();
        if found.iter().all(Option::is_none) {
            if (0..count).any(|h| base("base_acceleration", h).is_some()) {
                return Err(
                    "a joint fit of the vehicle takes the base displacement of every wheel \
                     (quantity base_displacement); base accelerations are not supported for \
                     several wheels: record the posters' displacement"
                        .into(),
                );
            }
            return Ok(None);
        }
        let missing: Vec<String> = (0..count)
            .filter(|&h| found[h].is_none())
            .map(|h| format!("harvester = {h}"))
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "a joint fit needs the base displacement of every wheel: none for {} (each \
                 wheel's base_displacement channel needs its `harvester = N` in the rig)",
                missing.join(", ")
            ));
        }
        let group = found[0].map_or(0, |(g, _)| g);
        if found.iter().any(|f| f.is_some_and(|(g, _)| g != group)) {
            return Err(
                "a joint fit needs every wheel's base displacement in one group (one clock)".into(),
            );
        }
        let grp = &groups[group];
        let column = |h: usize| found[h].map_or(0, |(_, c)| c);
        let mut outputs: Vec<FitOutput> = (1..count)
            .map(|h| FitOutput {
                column: column(h),
                quantity: BASE_QUANTITY.to_string(),
                harvester: h,
                name: grp.channels[column(h)].name.clone(),
            })
            .collect();
        let measured = grp.channels.iter().enumerate().filter(|(_, c)| {
            OUTPUT_QUANTITIES.contains(&c.quantity.as_str()) && !is_input(&c.quantity)
        });
        outputs.extend(measured.map(|(column, c)| FitOutput {
            column,
            quantity: c.quantity.clone(),
            harvester: rig.harvester_of(&c.name),
            name: c.name.clone(),
        }));
        if outputs.len() < count {
            return Err(format!(
                "group {} has no channel the model predicts (quantities {})",
                grp.name,
                OUTPUT_QUANTITIES.join(", ")
            ));
        }
        Ok(Some(FitChannels {
            group,
            input: column(0),
            input_kind: BaseInput::Displacement,
            outputs,
            stage: None,
            input_name: grp.channels[column(0)].name.clone(),
            input_quantity: BASE_QUANTITY.to_string(),
        }))
    }

    /// Why the joint fit was chosen, for the user.
    pub fn describe_joint(&self) -> String {
        let mut bases = vec![format!("`{}`", self.input_name)];
        bases.extend(
            (self.outputs.iter())
                .filter(|o| o.quantity == BASE_QUANTITY)
                .map(|o| format!("`{}`", o.name)),
        );
        format!(
            "input: base displacement of every wheel ({}): a four-poster, so the whole vehicle \
             model is fitted jointly to all {} measured outputs (per-axle keys, as the rig shares \
             [model.front] and [model.rear]; started from the rig's values). Without the base \
             channels each corner's suspension stage is fitted from its wheel motion instead",
            bases.join(", "),
            self.outputs.len() + 1 - bases.len()
        )
    }
}

/// One of the body's modes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BodyMode {
    /// `heave`, `pitch` or `roll`: the body coordinate that dominates
    /// its eigenvector.
    pub name: String,
    pub freq_hz: f64,
    pub damping_ratio: f64,
}

/// The body's heave, pitch (and roll) modes of `model`: of the complex
/// eigenvalue pairs of the state matrix, for each body coordinate the one
/// whose eigenvector puts the largest share of its modal kinetic-energy
/// measure `M_ii |phi_i|^2` (over the coordinates `q`, the first states)
/// on that coordinate. Natural frequency `|lambda| / 2 pi`, damping ratio
/// `-Re lambda / |lambda|`. Empty for a quarter car.
pub fn body_modes(model: &Model) -> Vec<BodyMode> {
    let mech = &model.mechanics;
    let a = &model.ss.a;
    let n = mech.dof();
    let body: Vec<(usize, &str)> = (mech.coordinates.iter().enumerate())
        .filter_map(|(i, c)| match *c {
            "z" => Some((i, "heave")),
            "pitch" => Some((i, "pitch")),
            "roll" => Some((i, "roll")),
            _ => None,
        })
        .collect();
    if body.is_empty() {
        return Vec::new();
    }
    // Per oscillatory eigenvalue: the energy share of each coordinate.
    let shares: Vec<(Complex<f64>, Vec<f64>)> = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 1e-9 * l.norm().max(1.0))
        .filter_map(|&l| {
            let v = eigenvector(a, l)?;
            let e: Vec<f64> = (0..n)
                .map(|i| mech.mass[(i, i)] * v[i].norm_sqr())
                .collect();
            let total: f64 = e.iter().sum();
            (total > 0.0).then(|| (l, e.iter().map(|x| x / total).collect()))
        })
        .collect();
    body.iter()
        .filter_map(|&(i, name)| {
            let (l, _) = shares.iter().max_by(|x, y| x.1[i].total_cmp(&y.1[i]))?;
            Some(BodyMode {
                name: name.to_string(),
                freq_hz: l.norm() / (2.0 * PI),
                damping_ratio: -l.re / l.norm(),
            })
        })
        .collect()
}

/// The eigenvector of `a` for eigenvalue `l`, by inverse iteration from a
/// shift just off `l` (two steps; the shifted matrix is nearly singular
/// in exactly that direction).
fn eigenvector(a: &DMatrix<f64>, l: Complex<f64>) -> Option<DVector<Complex<f64>>> {
    let n = a.nrows();
    let shift = l + Complex::new(1e-9, 1e-9) * l.norm().max(1.0);
    let m = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(a[(i, j)], 0.0)
            - if i == j {
                shift
            } else {
                Complex::new(0.0, 0.0)
            }
    });
    let lu = m.lu();
    let mut v = DVector::from_fn(n, |i, _| Complex::new(1.0 + i as f64 * 0.1, 0.3));
    for _ in 0..2 {
        v = lu.solve(&v)?;
        let norm = v.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        v.unscale_mut(norm);
    }
    Some(v)
}
