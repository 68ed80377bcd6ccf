//! The suspension stage of one corner: the body-side mass with the strut
//! spring, damper and harvester between it and the wheel, driven by the
//! measured wheel motion (a road test, where no one measures the road).
//!
//! No new physics: the corner's quarter car is assembled by
//! `model::mechanics` as for any rig, and the wheel is then prescribed.
//! With `q = x1 T_w + z T_z` (`T_w = [1, 1]`, a rigid translation;
//! `T_z = [0, 1]`, the strut extension `z = x2 - x1`), the row of `T_z`
//! of `M q'' + C q' + K q = ...` is
//!
//! ```text
//! M_zz z'' + C_zz z' + K_zz z + G i = -M_zw a,   L i' + R i = G z'
//! ```
//!
//! (`C T_w = 0` and `K T_w` is the tyre's, which `T_z` does not see), a
//! 1-DOF base-excited system whose input is the wheel acceleration `a`:
//! it is built as a one-coordinate `Mechanics` whose "input stiffness" is
//! the d'Alembert force `-M_zw`. The inerter of the indirect drive (the
//! equivalent mass across the strut) enters `M_zz` but not `M_zw`, the
//! direct drive's coil and the double-speed drive's racks and pinions
//! both, as the Lagrangian says. The body-side acceleration is `z'' + a`.
//!
//! A half or full car is split into corners: the body-side mass of a
//! corner is the body's static share on it (lever rule over the axle
//! distances and, for a full car, the track). That is exact when the
//! body's pitch (and roll) inertia makes the corners independent
//! (`I_pitch = m a b`, a dynamic index of 1) and an approximation
//! otherwise: the corners then couple through the body.
//!
//! Owns the stage realisation; it must not fit or read data.

use super::{BaseInput, IdentifyError};
use crate::model::mechanics::{self, CornerPoints, Damper, Mechanics, Transducer};
use crate::model::{Model, StateSpace};
use crate::rig::{Layout, Rig, RigModel};
use nalgebra::{DMatrix, DVector};

/// Quantities the stage predicts, in the order of the realisation.
pub const STAGE_OUTPUTS: &[&str] = &[
    "voltage",
    "current",
    "force",
    "relative_displacement",
    "relative_velocity",
    "top_acceleration",
];

/// The wheel-side quantities that can drive the stage, preferred first.
pub const WHEEL_INPUTS: &[(&str, BaseInput)] = &[
    ("bottom_acceleration", BaseInput::Acceleration),
    ("bottom_displacement", BaseInput::Displacement),
];

/// The realisation of the stage takes the wheel acceleration.
pub const STAGE_INPUT: BaseInput = BaseInput::Acceleration;

/// The keys a stage fit takes by default for corner `harvester`, dotted
/// as the rig spells them (`harvester.bl_tm`, `model.c2_ns_per_m`,
/// `model.k2_n_per_m`; `model.front.c2_ns_per_m` on a half car).
pub fn default_keys(rig: &Rig, harvester: usize) -> Vec<String> {
    let prefix = corner_prefix(rig, harvester);
    vec![
        "harvester.bl_tm".to_string(),
        format!("{prefix}c2_ns_per_m"),
        format!("{prefix}k2_n_per_m"),
    ]
}

/// The tyre keys of corner `harvester`, which a stage fit cannot see.
pub fn tyre_keys(rig: &Rig, harvester: usize) -> Vec<String> {
    let prefix = corner_prefix(rig, harvester);
    vec![
        format!("{prefix}k1_n_per_m"),
        format!("{prefix}c1_ns_per_m"),
    ]
}

/// `model.` for a quarter car, `model.front.` / `model.rear.` for the
/// corners of a half or full car.
fn corner_prefix(rig: &Rig, harvester: usize) -> &'static str {
    match rig.model.as_ref().map(|m| &m.layout) {
        Some(Layout::HalfCar { .. }) if harvester == 0 => "model.front.",
        Some(Layout::HalfCar { .. }) => "model.rear.",
        Some(Layout::FullCar { .. }) if harvester < 2 => "model.front.",
        Some(Layout::FullCar { .. }) => "model.rear.",
        _ => "model.",
    }
}

/// The name a stage key has in results: a corner's key as the quarter
/// car's (`model.front.c2_ns_per_m` is `c2_ns_per_m`, as
/// `model.c2_ns_per_m` is), the corner being the result's.
pub fn display_name(key: &str) -> String {
    let quarter = ["model.front.", "model.rear."]
        .iter()
        .find_map(|p| key.strip_prefix(p))
        .map_or(key.to_string(), |rest| format!("model.{rest}"));
    super::params::display_name(&quarter)
}

/// Number of corners (harvesters) of the rig's layout.
pub fn corners(rig: &Rig) -> usize {
    match rig.model.as_ref().map(|m| &m.layout) {
        Some(Layout::HalfCar { .. }) => 2,
        Some(Layout::FullCar { .. }) => 4,
        _ => 1,
    }
}

/// The quarter car of corner `harvester`: its corner with the body's
/// static share on it (module docs).
fn corner_quarter_car(model: &RigModel, harvester: usize) -> Option<RigModel> {
    let (corner, m2_kg) = match &model.layout {
        Layout::QuarterCar { corner, m2_kg } if harvester == 0 => (*corner, *m2_kg),
        Layout::HalfCar { body, front, rear } if harvester < 2 => {
            let wheelbase = body.front_axle_m + body.rear_axle_m;
            match harvester {
                0 => (*front, body.mass_kg * body.rear_axle_m / wheelbase),
                _ => (*rear, body.mass_kg * body.front_axle_m / wheelbase),
            }
        }
        Layout::FullCar { body, front, rear } if harvester < 4 => {
            let wheelbase = body.front_axle_m + body.rear_axle_m;
            let track = body.left_track_m + body.right_track_m;
            let (axle, share_axle) = match harvester {
                0 | 1 => (*front, body.rear_axle_m / wheelbase),
                _ => (*rear, body.front_axle_m / wheelbase),
            };
            // fl, rl on the left: their share is the right track's lever.
            let side = match harvester {
                0 | 2 => body.right_track_m / track,
                _ => body.left_track_m / track,
            };
            (axle, body.mass_kg * share_axle * side)
        }
        _ => return None,
    };
    Some(RigModel {
        layout: Layout::QuarterCar { corner, m2_kg },
        drive: model.drive,
        harvester: model.harvester,
    })
}

/// The quarter car of corner `harvester` of `rig` (the body's static
/// share on it, module docs), assembled: coordinates `[x1, x2]`, wheel and
/// body side, for the road estimate's tyre force.
pub fn corner_mechanics(rig: &Rig, harvester: usize) -> Result<Mechanics, IdentifyError> {
    let full = rig
        .model_for("identify")
        .map_err(|e| IdentifyError::Model(e.to_string()))?;
    let quarter = corner_quarter_car(full, harvester).ok_or(IdentifyError::NoCorner {
        harvester,
        corners: corners(rig),
    })?;
    Ok(mechanics::assemble(&quarter))
}

/// The stage model of corner `harvester` of `rig`: its mechanics (one
/// coordinate, the strut extension) and a realisation whose input is the
/// wheel acceleration, with the outputs of [`STAGE_OUTPUTS`] named as the
/// whole rig names them.
pub fn stage_model(rig: &Rig, harvester: usize) -> Result<Model, IdentifyError> {
    let mech = stage_mechanics(&corner_mechanics(rig, harvester)?);
    let ss = StateSpace::from_mechanics(&mech).map_err(|e| IdentifyError::Model(e.to_string()))?;
    let whole = Model::from_rig(rig).map_err(|e| IdentifyError::Model(e.to_string()))?;
    Ok(Model {
        ss: stage_outputs(ss, &whole.ss, harvester),
        mechanics: mech,
    })
}

/// The quarter car's mechanics with the wheel prescribed (module docs).
fn stage_mechanics(q: &Mechanics) -> Mechanics {
    let (m, c, k) = (&q.mass, &q.damping, &q.stiffness);
    let m_zz = m[(1, 1)];
    let m_zw = m[(1, 0)] + m[(1, 1)];
    let one = |v: f64| DMatrix::from_element(1, 1, v);
    let unit = DVector::from_element(1, 1.0);
    let t = &q.transducers[0];
    // The strut row over [x1, x2] is [-1, 1]: over z it is 1.
    let transducer = Transducer {
        strut: unit.clone(),
        ..t.clone()
    };
    Mechanics {
        coordinates: vec!["z"],
        inputs: vec!["wheel"],
        mass: one(m_zz),
        damping: one(c[(1, 1)]),
        stiffness: one(k[(1, 1)]),
        input_stiffness: one(-m_zw),
        input_damping: one(0.0),
        transducers: vec![transducer],
        corners: vec![CornerPoints {
            name: t.corner,
            wheel: DVector::zeros(1),
            body: unit.clone(),
            input: 0,
            tyre_k_n_per_m: 0.0,
            tyre_c_ns_per_m: 0.0,
        }],
        input_offset_m: vec![0.0],
        dampers: vec![Damper {
            p: unit,
            input: None,
            c_ns_per_m: c[(1, 1)],
        }],
    }
}

/// Keep the stage's outputs, the body-side acceleration as `z'' + a`,
/// each on corner `harvester` and named as the whole rig's output.
fn stage_outputs(ss: StateSpace, whole: &StateSpace, harvester: usize) -> StateSpace {
    let rows: Vec<usize> = STAGE_OUTPUTS
        .iter()
        .filter_map(|q| ss.outputs.iter().position(|o| o.quantity == *q))
        .collect();
    let mut out = super::timefit::select_outputs(&ss, &rows);
    for (r, o) in out.outputs.iter_mut().enumerate() {
        if o.quantity == "top_acceleration" {
            out.d[(r, 0)] += 1.0;
        }
        o.harvester = Some(harvester);
        if let Some(w) = whole
            .outputs
            .iter()
            .find(|w| w.measures(o.quantity, harvester))
        {
            o.name = w.name.clone();
        }
    }
    out.corner_names = vec![whole.corner_names.get(harvester).copied().unwrap_or("")];
    out
}
