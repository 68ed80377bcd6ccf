//! From TOML text (plus overrides) to a checked [`Rig`](super::Rig), and the
//! dotted numeric keys of a rig (`Rig::value`, `Rig::numeric_keys`).
//!
//! The steps: `doc` reads the text into values that know their origin and
//! lays the `--set` overrides on top; `schema` (with `reader` and
//! `indirect`, `sources` and `channels`) takes every key out into typed,
//! checked values and reports anything left over. This module owns [`RigError`], the one error type of
//! the rig module; every variant names where the bad value came from.

mod channels;
mod indirect;
mod reader;
mod schema;
mod sources;
#[cfg(test)]
mod tests;

use super::doc::{Document, Origin};
use super::{Drive, Layout, Override, Rig};
use std::path::PathBuf;

/// Everything that can be wrong with a rig file or a `--set` override.
/// `Display` gives one line that starts with the origin.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("cannot read rig file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{origin}: TOML syntax error: {message}")]
    Syntax { origin: Origin, message: String },
    /// A `--set` that cannot be laid on the document at all.
    #[error("{origin}: {problem}")]
    BadOverride { origin: Origin, problem: String },
    /// A key the table does not accept (or only accepts for another layout
    /// or drive, or it belongs in another table: `note` says so).
    #[error("{origin}: unknown key `{key}`{}", unknown_hint(.suggestion, .accepted, .note))]
    UnknownKey {
        origin: Origin,
        key: String,
        /// The nearest accepted key, when one is close.
        suggestion: Option<&'static str>,
        /// Every key the table accepts.
        accepted: &'static [&'static str],
        /// E.g. `drive = "indirect"`, when another choice accepts the key.
        note: Option<String>,
    },
    /// `location` is the table's header, or the file when it has none.
    #[error("{location}: missing required key `{key}`{} in {table}", or_key(.alternative))]
    MissingKey {
        location: String,
        key: String,
        table: String,
        alternative: Option<String>,
    },
    #[error("{location}: missing required table [{table}] (keys: {})", .keys.join(", "))]
    MissingTable {
        location: String,
        table: String,
        keys: Vec<String>,
    },
    #[error("{origin}: `{key}` must be {expected}, found {found}")]
    WrongType {
        origin: Origin,
        key: String,
        expected: &'static str,
        found: String,
    },
    /// A number that is physically impossible.
    #[error("{origin}: `{key}` = {value} is impossible: {rule}")]
    Invalid {
        origin: Origin,
        key: String,
        value: f64,
        rule: String,
    },
    #[error(
        "{origin}: `{key}` = \"{value}\" is not one of {}{}",
        quoted(.accepted), did_you_mean(.suggestion)
    )]
    UnknownChoice {
        origin: Origin,
        key: String,
        value: String,
        suggestion: Option<&'static str>,
        accepted: &'static [&'static str],
    },
    /// Two alternative forms of one quantity are both given.
    #[error("{origin}: `{key}` conflicts with `{other}` ({other_origin}): {rule}")]
    Conflict {
        origin: Origin,
        key: String,
        other: String,
        other_origin: Box<Origin>,
        rule: &'static str,
    },
    /// A key that only makes sense together with another, absent one.
    #[error("{origin}: `{key}` needs `{needs}` too: {rule}")]
    Requires {
        origin: Origin,
        key: String,
        needs: String,
        rule: &'static str,
    },
    /// A name that must be unique (of a channel, of a source) is taken.
    /// A defaulted source name has the table's position as origin.
    #[error(
        "{origin}: `{key}` = \"{name}\" is already the name of `{}` ({}): \
         {what} names must be unique",
        .first.0, .first.1
    )]
    Duplicate {
        origin: Origin,
        key: String,
        name: String,
        /// The dotted key and origin of the first holder of the name.
        first: Box<(String, Origin)>,
        /// "channel" or "source".
        what: &'static str,
    },
    /// A channel's `source` that names none of the rig's sources.
    #[error(
        "{origin}: `{key}` = \"{value}\" is not the name of a source; sources: {}{}",
        quoted(&.names.iter().map(String::as_str).collect::<Vec<_>>()),
        did_you_mean(&nearest_name(.value, .names))
    )]
    UnknownSource {
        origin: Origin,
        key: String,
        value: String,
        /// The rig's source names.
        names: Vec<String>,
    },
}

fn nearest_name<'n>(value: &str, names: &'n [String]) -> Option<&'n str> {
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    reader::nearest(value, &names)
}

fn unknown_hint(suggestion: &Option<&str>, accepted: &[&str], note: &Option<String>) -> String {
    match (note, suggestion) {
        (Some(note), _) => format!(": {note}"),
        (None, Some(_)) => did_you_mean(suggestion),
        (None, None) => format!("; accepted keys here: {}", accepted.join(", ")),
    }
}

fn did_you_mean(suggestion: &Option<&str>) -> String {
    suggestion
        .as_ref()
        .map_or_else(String::new, |s| format!("; did you mean `{s}`?"))
}

fn or_key(alternative: &Option<String>) -> String {
    alternative
        .as_ref()
        .map_or_else(String::new, |a| format!(" (or `{a}`)"))
}

fn quoted(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    quoted.join(", ")
}

/// The keys of a table that an override of `key` in it beats: the derived
/// forms `schema` and `indirect` let a `--set` value win over (`bl_tm` over
/// the generator constant, `equivalent_mass_kg` over its eq 4.18
/// components, `loss_damping_ns_per_m` over the efficiencies).
pub(super) fn beaten_by_override(key: &str) -> Vec<&'static str> {
    match key {
        "bl_tm" => vec!["generator_constant_vs_per_rad"],
        "equivalent_mass_kg" => schema::MASS_COMPONENTS.iter().map(|(k, _)| *k).collect(),
        "loss_damping_ns_per_m" => schema::EFFICIENCIES.to_vec(),
        _ => Vec::new(),
    }
}

pub(super) fn parse_rig(text: &str, origin: &str, overrides: &[Override]) -> Result<Rig, RigError> {
    let mut doc = Document::read(text, origin)?;
    for set in overrides {
        doc.apply(set)?;
    }
    let parts = schema::read(&doc)?;
    Ok(Rig {
        name: parts.name,
        description: parts.description,
        model: parts.model,
        text: text.to_string(),
        origin: origin.to_string(),
        overrides: overrides.to_vec(),
        channels: parts.channels,
        sources: parts.sources,
    })
}

pub(super) fn numeric_value(rig: &Rig, key: &str) -> Option<f64> {
    let mut found = None;
    visit_numbers(rig, &mut |table, name, value| {
        let matches = key
            .strip_prefix(table)
            .and_then(|rest| rest.strip_prefix('.'))
            .is_some_and(|rest| rest == name);
        if matches && found.is_none() {
            found = Some(value);
        }
    });
    found
}

pub(super) fn numeric_keys(rig: &Rig) -> Vec<String> {
    let mut keys = Vec::new();
    visit_numbers(rig, &mut |table, name, _| {
        keys.push(format!("{table}.{name}"))
    });
    keys
}

/// Calls `f(table, key, value)` for every numeric key of `rig`, in file
/// order, spelled as the rig file spells it.
fn visit_numbers(rig: &Rig, f: &mut dyn FnMut(&str, &str, f64)) {
    let Some(model) = &rig.model else { return };
    match &model.layout {
        Layout::QuarterCar { corner, m2_kg } => {
            f("model", "m1_kg", corner.m1_kg);
            f("model", "m2_kg", *m2_kg);
            f("model", "k1_n_per_m", corner.k1_n_per_m);
            f("model", "k2_n_per_m", corner.k2_n_per_m);
            f("model", "c1_ns_per_m", corner.c1_ns_per_m);
            f("model", "c2_ns_per_m", corner.c2_ns_per_m);
        }
        Layout::HalfCar { body, front, rear } | Layout::FullCar { body, front, rear } => {
            let full = matches!(model.layout, Layout::FullCar { .. });
            f("model", "body_mass_kg", body.mass_kg);
            f("model", "pitch_inertia_kg_m2", body.pitch_inertia_kg_m2);
            f("model", "front_axle_m", body.front_axle_m);
            f("model", "rear_axle_m", body.rear_axle_m);
            if full {
                f("model", "roll_inertia_kg_m2", body.roll_inertia_kg_m2);
                f("model", "left_track_m", body.left_track_m);
                f("model", "right_track_m", body.right_track_m);
            }
            for (table, c) in [("model.front", front), ("model.rear", rear)] {
                f(table, "m1_kg", c.m1_kg);
                f(table, "k1_n_per_m", c.k1_n_per_m);
                f(table, "c1_ns_per_m", c.c1_ns_per_m);
                f(table, "k2_n_per_m", c.k2_n_per_m);
                f(table, "c2_ns_per_m", c.c2_ns_per_m);
            }
        }
    }
    let h = &model.harvester;
    f("harvester", "bl_tm", h.bl_tm);
    f("harvester", "coil_resistance_ohm", h.coil_resistance_ohm);
    f("harvester", "coil_inductance_h", h.coil_inductance_h);
    f("harvester", "load_resistance_ohm", h.load_resistance_ohm);
    visit_drive(&model.drive, f);
}

fn visit_drive(drive: &Drive, f: &mut dyn FnMut(&str, &str, f64)) {
    match *drive {
        Drive::Direct {
            magnet_mass_kg,
            coil_mass_kg,
            mechanical_damping_ns_per_m,
        } => {
            f("drive", "magnet_mass_kg", magnet_mass_kg);
            f("drive", "coil_mass_kg", coil_mass_kg);
            f(
                "drive",
                "mechanical_damping_ns_per_m",
                mechanical_damping_ns_per_m,
            );
        }
        Drive::DoubleSpeed {
            magnet_mass_kg,
            coil_mass_kg,
            pinion_mass_kg,
            pinion_inertia_kg_m2,
            pinion_radius_m,
            amplification,
            mechanical_damping_ns_per_m,
        } => {
            f("drive", "magnet_mass_kg", magnet_mass_kg);
            f("drive", "coil_mass_kg", coil_mass_kg);
            f("drive", "pinion_mass_kg", pinion_mass_kg);
            f("drive", "pinion_inertia_kg_m2", pinion_inertia_kg_m2);
            f("drive", "pinion_radius_m", pinion_radius_m);
            f("drive", "amplification", amplification);
            f(
                "drive",
                "mechanical_damping_ns_per_m",
                mechanical_damping_ns_per_m,
            );
        }
        Drive::Indirect {
            gear_ratio,
            rotor_radius_m,
            equivalent_radius_m,
            equivalent_mass_kg,
            loss_damping_ns_per_m,
        } => {
            f("drive", "gear_ratio", gear_ratio);
            f("drive", "rotor_radius_m", rotor_radius_m);
            f("drive", "equivalent_radius_m", equivalent_radius_m);
            f("drive", "equivalent_mass_kg", equivalent_mass_kg);
            f("drive", "loss_damping_ns_per_m", loss_damping_ns_per_m);
        }
    }
}
