//! Rig descriptions: the typed, checked contents of a `rigs/*.toml` file.
//!
//! This module owns the rig file format: the raw TOML document with the
//! origin (file, line, column, or a `--set` argument) of every value, the
//! one step that turns it into the typed [`Rig`], and the errors that name
//! where a bad value came from. It must not build matrices or simulate:
//! that is `model`'s job.

mod doc;
mod parse;

pub use doc::{Origin, Override};
pub use parse::RigError;

use std::path::PathBuf;

/// A checked rig description. Every quantity in SI units; names as in the
/// rig file.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    pub name: String,
    pub description: String,
    pub layout: Layout,
    pub drive: Drive,
    pub harvester: Harvester,
    /// The TOML text exactly as read (recorded into recordings later).
    pub text: String,
    /// Where the text came from (a path, or e.g. "<builtin>").
    pub origin: String,
    /// The `--set` overrides applied on top of `text`, in order.
    pub overrides: Vec<Override>,
}

/// The mechanical layout. The wheel (bottom) side of every corner is a mass
/// on a tyre spring and damper to the road; the strut (spring, damper and
/// harvester) joins it to the body (top) mass.
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// 2-DOF: `[model] m1_kg, m2_kg, k1_n_per_m, k2_n_per_m, c1_ns_per_m, c2_ns_per_m`.
    QuarterCar { corner: Corner, m2_kg: f64 },
    /// 4-DOF: body heave and pitch, front and rear wheel.
    HalfCar {
        body: Body,
        front: Corner,
        rear: Corner,
    },
    /// 7-DOF: body heave, pitch and roll, four wheels.
    FullCar {
        body: Body,
        front: Corner,
        rear: Corner,
    },
}

/// One corner: the wheel (bottom) mass with its tyre, and the strut spring
/// and damper to the body. Keys as in the quarter car: `m1_kg`,
/// `k1_n_per_m`, `c1_ns_per_m` (wheel and tyre), `k2_n_per_m`,
/// `c2_ns_per_m` (suspension).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    pub m1_kg: f64,
    pub k1_n_per_m: f64,
    pub c1_ns_per_m: f64,
    pub k2_n_per_m: f64,
    pub c2_ns_per_m: f64,
}

/// The rigid body of a half or full car.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// `body_mass_kg`
    pub mass_kg: f64,
    /// `pitch_inertia_kg_m2`
    pub pitch_inertia_kg_m2: f64,
    /// `roll_inertia_kg_m2` (full car only; 0 for a half car)
    pub roll_inertia_kg_m2: f64,
    /// `front_axle_m`: centre of gravity to the front axle.
    pub front_axle_m: f64,
    /// `rear_axle_m`: centre of gravity to the rear axle.
    pub rear_axle_m: f64,
    /// `left_track_m`: centre of gravity to the left wheels (full car only).
    pub left_track_m: f64,
    /// `right_track_m`: centre of gravity to the right wheels (full car only).
    pub right_track_m: f64,
}

/// How the strut's relative motion drives the generator (`[model] drive`
/// selects the variant; its keys live in the `[drive]` table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Magnets on the wheel side, coil on the body side (thesis eq 4.10).
    Direct {
        /// `magnet_mass_kg`, added to the wheel mass (default 0).
        magnet_mass_kg: f64,
        /// `coil_mass_kg`, added to the body side (default 0).
        coil_mass_kg: f64,
        /// `mechanical_damping_ns_per_m`, extra strut damping (default 0).
        mechanical_damping_ns_per_m: f64,
    },
    /// Rack and pinion: coil and magnets move in opposite directions
    /// (thesis section 4.2, Table 4.2). The coil-to-magnet speed is
    /// `(1 + amplification)` times the strut speed.
    DoubleSpeed {
        magnet_mass_kg: f64,
        coil_mass_kg: f64,
        pinion_mass_kg: f64,
        pinion_inertia_kg_m2: f64,
        pinion_radius_m: f64,
        /// `amplification`, n of eq 4.13 (default 1).
        amplification: f64,
        /// `mechanical_damping_ns_per_m`, c_s (thesis: 32 Ns/m).
        mechanical_damping_ns_per_m: f64,
    },
    /// Arm-teeth flywheel and gearbox to a rotary generator (thesis section
    /// 4.3, Table 4.3). The EMF is `k_e * j / r_e * v_rel` with
    /// `k_e = bl_tm * rotor_radius_m`.
    Indirect {
        /// `gear_ratio`, j.
        gear_ratio: f64,
        /// `rotor_radius_m`, r_g.
        rotor_radius_m: f64,
        /// `equivalent_radius_m`, r_e.
        equivalent_radius_m: f64,
        /// `equivalent_mass_kg`, m_s (eq 4.18): given, or computed from the
        /// component inertias in the rig file.
        equivalent_mass_kg: f64,
        /// `loss_damping_ns_per_m`, c_L: given, or computed from the
        /// efficiencies in the rig file.
        loss_damping_ns_per_m: f64,
    },
}

/// The generator's electrical side, `[harvester]`. One identical harvester
/// sits in every strut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Harvester {
    pub bl_tm: f64,
    pub coil_resistance_ohm: f64,
    pub coil_inductance_h: f64,
    pub load_resistance_ohm: f64,
}

impl Rig {
    /// Parse and check a rig file's text; `origin` names it in errors
    /// (usually its path). `overrides` are `--set key=value` arguments,
    /// applied on top of the text and checked the same way.
    pub fn parse(text: &str, origin: &str, overrides: &[Override]) -> Result<Rig, RigError> {
        parse::parse_rig(text, origin, overrides)
    }

    /// Read a rig file from disk.
    pub fn load(path: &std::path::Path, overrides: &[Override]) -> Result<Rig, RigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: PathBuf::from(path),
            source,
        })?;
        Self::parse(&text, &path.display().to_string(), overrides)
    }

    /// The same rig with one more override (e.g. `harvester.bl_tm`), checked
    /// as `--set` is. Used by identification to move parameters.
    pub fn with_value(&self, key: &str, value: f64) -> Result<Rig, RigError> {
        let mut overrides = self.overrides.clone();
        overrides.push(Override::number(key, value));
        Self::parse(&self.text, &self.origin, &overrides)
    }

    /// The value of a numeric key as the rig file spells it (e.g.
    /// `model.m1_kg`, `harvester.bl_tm`, `model.front.k1_n_per_m`,
    /// `drive.gear_ratio`), after defaults and derivations.
    pub fn value(&self, key: &str) -> Option<f64> {
        parse::numeric_value(self, key)
    }

    /// Every numeric key this rig has, dotted as in `value`.
    pub fn numeric_keys(&self) -> Vec<String> {
        parse::numeric_keys(self)
    }
}
