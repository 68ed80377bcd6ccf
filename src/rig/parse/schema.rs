//! The rig file schema: which keys each table accepts, their rules and
//! defaults, and the derivations (thesis eqs 4.18 and 4.19). Turns the raw
//! document into the typed parts of a [`Rig`](crate::rig::Rig) in one pass;
//! knows nothing of TOML syntax or `--set` (that is `doc`).
//!
//! Alternatives: `drive.equivalent_mass_kg` or its components,
//! `drive.loss_damping_ns_per_m` or the three efficiencies, `harvester.bl_tm`
//! or `harvester.generator_constant_vs_per_rad`. Giving both forms in the
//! file is an error; but when the first (typed) key comes from `--set` it
//! wins and the other form is checked and then ignored, so that
//! `Rig::with_value` can move a derived value of any rig.

use super::RigError;
use super::reader::{Number, Reader, Rule};
use super::{channels, sources};
use crate::rig::doc::Document;
use crate::rig::{Body, Channel, Corner, Drive, Harvester, Layout, RigModel, SourceSpec};

const MASS: Rule = Rule::positive("a mass");
pub(super) const ADDED_MASS: Rule = Rule::non_negative("a mass");
const STIFFNESS: Rule = Rule::non_negative("a stiffness");
pub(super) const DAMPING: Rule = Rule::non_negative("a damping coefficient");
const INERTIA: Rule = Rule::positive("a moment of inertia");
pub(super) const ADDED_INERTIA: Rule = Rule::non_negative("a moment of inertia");
const DISTANCE: Rule = Rule::positive("a distance");
pub(super) const RADIUS: Rule = Rule::positive("a radius");
pub(super) const COMPONENT_RADIUS: Rule = Rule::non_negative("a radius");
pub(super) const RATIO: Rule = Rule::positive("a ratio");
const RESISTANCE: Rule = Rule::positive("a resistance");
const INDUCTANCE: Rule = Rule::non_negative("an inductance");
const FORCE_CONSTANT: Rule = Rule::non_negative("a force or generator constant");
pub(super) const EFFICIENCY: Rule = Rule::fraction("an efficiency");

const ROOT: &[&str] = &[
    "name",
    "description",
    "model",
    "harvester",
    "drive",
    "source",
    "channel",
];

const QUARTER_CAR: &[&str] = &[
    "layout",
    "drive",
    "m1_kg",
    "m2_kg",
    "k1_n_per_m",
    "k2_n_per_m",
    "c1_ns_per_m",
    "c2_ns_per_m",
];
const HALF_CAR: &[&str] = &[
    "layout",
    "drive",
    "body_mass_kg",
    "pitch_inertia_kg_m2",
    "front_axle_m",
    "rear_axle_m",
    "front",
    "rear",
];
const FULL_CAR: &[&str] = &[
    "layout",
    "drive",
    "body_mass_kg",
    "pitch_inertia_kg_m2",
    "roll_inertia_kg_m2",
    "front_axle_m",
    "rear_axle_m",
    "left_track_m",
    "right_track_m",
    "front",
    "rear",
];
/// Every key `[model]` accepts for some layout (see `union_is_complete`).
const ANY_LAYOUT: &[&str] = &[
    "layout",
    "drive",
    "m1_kg",
    "m2_kg",
    "k1_n_per_m",
    "k2_n_per_m",
    "c1_ns_per_m",
    "c2_ns_per_m",
    "body_mass_kg",
    "pitch_inertia_kg_m2",
    "front_axle_m",
    "rear_axle_m",
    "front",
    "rear",
    "roll_inertia_kg_m2",
    "left_track_m",
    "right_track_m",
];
const CORNER: &[&str] = &[
    "m1_kg",
    "k1_n_per_m",
    "c1_ns_per_m",
    "k2_n_per_m",
    "c2_ns_per_m",
];

const HARVESTER: &[&str] = &[
    "bl_tm",
    "coil_resistance_ohm",
    "coil_inductance_h",
    "load_resistance_ohm",
];
const HARVESTER_INDIRECT: &[&str] = &[
    "bl_tm",
    "generator_constant_vs_per_rad",
    "coil_resistance_ohm",
    "coil_inductance_h",
    "load_resistance_ohm",
];

const DIRECT: &[&str] = &[
    "magnet_mass_kg",
    "coil_mass_kg",
    "mechanical_damping_ns_per_m",
];
const DOUBLE_SPEED: &[&str] = &[
    "magnet_mass_kg",
    "coil_mass_kg",
    "pinion_mass_kg",
    "pinion_inertia_kg_m2",
    "pinion_radius_m",
    "amplification",
    "mechanical_damping_ns_per_m",
];
/// The components of the equivalent mass, thesis eq 4.18, with their rules.
pub(super) const MASS_COMPONENTS: &[(&str, Rule)] = &[
    ("top_plate_mass_kg", ADDED_MASS),
    ("flywheel_inertia_kg_m2", ADDED_INERTIA),
    ("arm_inertia_kg_m2", ADDED_INERTIA),
    ("carrier_inertia_kg_m2", ADDED_INERTIA),
    ("planet_inertia_kg_m2", ADDED_INERTIA),
    ("planet_mass_kg", ADDED_MASS),
    ("planet_radius_m", COMPONENT_RADIUS),
    ("generator_inertia_kg_m2", ADDED_INERTIA),
    ("sun_inertia_kg_m2", ADDED_INERTIA),
];
pub(super) const EFFICIENCIES: &[&str] = &[
    "efficiency_top_plate",
    "efficiency_gearbox",
    "efficiency_generator",
];
const INDIRECT: &[&str] = &[
    "gear_ratio",
    "rotor_radius_m",
    "equivalent_radius_m",
    "equivalent_mass_kg",
    "top_plate_mass_kg",
    "flywheel_inertia_kg_m2",
    "arm_inertia_kg_m2",
    "carrier_inertia_kg_m2",
    "planet_inertia_kg_m2",
    "planet_mass_kg",
    "planet_radius_m",
    "generator_inertia_kg_m2",
    "sun_inertia_kg_m2",
    "loss_damping_ns_per_m",
    "efficiency_top_plate",
    "efficiency_gearbox",
    "efficiency_generator",
];

/// Every key `[drive]` accepts for some drive (see `union_is_complete`).
const ANY_DRIVE: &[&str] = &[
    "magnet_mass_kg",
    "coil_mass_kg",
    "mechanical_damping_ns_per_m",
    "pinion_mass_kg",
    "pinion_inertia_kg_m2",
    "pinion_radius_m",
    "amplification",
    "gear_ratio",
    "rotor_radius_m",
    "equivalent_radius_m",
    "equivalent_mass_kg",
    "top_plate_mass_kg",
    "flywheel_inertia_kg_m2",
    "arm_inertia_kg_m2",
    "carrier_inertia_kg_m2",
    "planet_inertia_kg_m2",
    "planet_mass_kg",
    "planet_radius_m",
    "generator_inertia_kg_m2",
    "sun_inertia_kg_m2",
    "loss_damping_ns_per_m",
    "efficiency_top_plate",
    "efficiency_gearbox",
    "efficiency_generator",
];

#[derive(Clone, Copy, Debug, PartialEq)]
enum LayoutKind {
    Quarter,
    Half,
    Full,
}

const LAYOUT_NAMES: &[&str] = &["quarter-car", "half-car", "full-car"];
const LAYOUTS: &[LayoutKind] = &[LayoutKind::Quarter, LayoutKind::Half, LayoutKind::Full];

#[derive(Clone, Copy, Debug, PartialEq)]
enum DriveKind {
    Direct,
    DoubleSpeed,
    Indirect,
}

const DRIVE_NAMES: &[&str] = &["direct", "double-speed", "indirect"];
const DRIVES: &[DriveKind] = &[
    DriveKind::Direct,
    DriveKind::DoubleSpeed,
    DriveKind::Indirect,
];

/// The typed contents of a rig file (what `Rig` holds besides its source).
#[derive(Debug)]
pub(super) struct Parts {
    pub name: String,
    pub description: String,
    pub model: Option<RigModel>,
    pub sources: Vec<SourceSpec>,
    pub channels: Vec<Channel>,
}

/// The one step from raw document to typed, checked values.
pub(super) fn read(doc: &Document) -> Result<Parts, RigError> {
    let mut root = Reader::root(&doc.origin, &doc.root, ROOT, home)?;
    let name = root.required_string("name")?.to_string();
    let description = root.string("description")?.map_or("", |(s, _)| s);
    // Open every table first, so that a key in the wrong table is reported
    // as such before the table it belongs to reports it missing. Tables open
    // with the keys of every layout or drive; `Reader::only` then narrows.
    let model = root.table("model", ANY_LAYOUT)?;
    let harvester = root.table("harvester", HARVESTER_INDIRECT)?;
    let drive_table = match root.table("drive", ANY_DRIVE) {
        Err(RigError::WrongType { .. }) if root_drive_is_a_word(doc) => {
            return Err(misplaced_drive(doc));
        }
        other => other?,
    };
    let source_tables = root.tables("source", sources::ANY_SOURCE, true)?;
    let channel_tables = root.tables("channel", channels::CHANNEL, false)?;
    let model = match (model, harvester, drive_table) {
        // A rig that only logs: no mechanics at all.
        (None, None, None) => None,
        // `[harvester]` or `[drive]` without the mechanics they belong to.
        (None, ..) => return Err(root.missing_table("model", QUARTER_CAR)),
        (Some(model), harvester, drive_table) => {
            Some(read_mechanics(&root, model, harvester, drive_table)?)
        }
    };
    let sources = sources::read(source_tables, &doc.origin)?;
    let layout = model.as_ref().map(|m| &m.layout);
    let channels = channels::read(channel_tables, layout, &sources)?;
    root.finish()?;
    Ok(Parts {
        name,
        description: description.to_string(),
        model,
        sources,
        channels,
    })
}

/// `[model]`, `[harvester]` and `[drive]`, once `[model]` is given.
fn read_mechanics<'d>(
    root: &Reader<'d>,
    model: Reader<'d>,
    harvester: Option<Reader<'d>>,
    drive_table: Option<Reader<'d>>,
) -> Result<RigModel, RigError> {
    let (layout, drive_kind) = read_model(model)?;
    let mut harvester =
        harvester.ok_or_else(|| root.missing_table("harvester", harvester_keys(drive_kind)))?;
    let coupling = read_harvester(&mut harvester, drive_kind)?;
    harvester.finish()?;
    let mut table = drive_table.unwrap_or_else(|| root.absent("drive", drive_keys(drive_kind)));
    let (drive, harvester) = read_drive(&mut table, drive_kind, coupling)?;
    table.finish()?;
    Ok(RigModel {
        layout,
        drive,
        harvester,
    })
}

/// The table that accepts `key` (for "it belongs in [harvester]"), spelled
/// as the reader labels tables.
fn home(key: &str) -> Option<&'static str> {
    let tables: [(&str, &[&str]); 7] = [
        ("", ROOT),
        ("[model]", ANY_LAYOUT),
        ("[harvester]", HARVESTER_INDIRECT),
        ("[drive]", ANY_DRIVE),
        ("[source]", sources::ANY_SOURCE),
        ("[[channel]]", channels::CHANNEL),
        ("a [[channel]]'s `can = { ... }`", channels::CAN_SIGNAL),
    ];
    tables
        .into_iter()
        .find(|(_, keys)| keys.contains(&key))
        .map(|(table, _)| table)
}

fn harvester_keys(kind: DriveKind) -> &'static [&'static str] {
    match kind {
        DriveKind::Indirect => HARVESTER_INDIRECT,
        _ => HARVESTER,
    }
}

fn drive_keys(kind: DriveKind) -> &'static [&'static str] {
    match kind {
        DriveKind::Direct => DIRECT,
        DriveKind::DoubleSpeed => DOUBLE_SPEED,
        DriveKind::Indirect => INDIRECT,
    }
}

/// `[drive]` holds the drive's parameters; the kind is `model.drive`. A
/// top-level `drive = "indirect"` (e.g. `--set drive=indirect`) is the
/// likely slip, so say so.
fn root_drive_is_a_word(doc: &Document) -> bool {
    use crate::rig::doc::Value;
    doc.root
        .get("drive")
        .is_some_and(|e| matches!(e.node.value, Value::String(_)))
}

fn misplaced_drive(doc: &Document) -> RigError {
    let entry = doc
        .root
        .get("drive")
        .expect("checked by root_drive_is_a_word");
    RigError::WrongType {
        origin: entry.node.origin.clone(),
        key: "drive".to_string(),
        expected: "a table ([drive] holds the drive's parameters; \
                   the drive kind is `model.drive`)",
        found: entry.node.value.describe(),
    }
}

fn read_model(mut model: Reader<'_>) -> Result<(Layout, DriveKind), RigError> {
    let kind = model.choice("layout", LAYOUT_NAMES, LAYOUTS)?;
    let drive = model.choice("drive", DRIVE_NAMES, DRIVES)?;
    let valid = match kind {
        LayoutKind::Quarter => QUARTER_CAR,
        LayoutKind::Half => HALF_CAR,
        LayoutKind::Full => FULL_CAR,
    };
    let choices = [
        ("quarter-car", QUARTER_CAR),
        ("half-car", HALF_CAR),
        ("full-car", FULL_CAR),
    ];
    model.only(valid, "layout", &choices)?;
    let layout = match kind {
        LayoutKind::Quarter => {
            let (corner, m2_kg) = read_quarter_car(&mut model)?;
            Layout::QuarterCar { corner, m2_kg }
        }
        LayoutKind::Half | LayoutKind::Full => {
            let body = read_body(&mut model, kind == LayoutKind::Full)?;
            let front = read_corner(model.required_table("front", CORNER)?)?;
            let rear = read_corner(model.required_table("rear", CORNER)?)?;
            match kind {
                LayoutKind::Half => Layout::HalfCar { body, front, rear },
                _ => Layout::FullCar { body, front, rear },
            }
        }
    };
    model.finish()?;
    Ok((layout, drive))
}

fn read_quarter_car(model: &mut Reader<'_>) -> Result<(Corner, f64), RigError> {
    let m1_kg = model.required("m1_kg", MASS)?;
    let m2_kg = model.required("m2_kg", MASS)?;
    let corner = Corner {
        m1_kg,
        k1_n_per_m: model.required("k1_n_per_m", STIFFNESS)?,
        k2_n_per_m: model.required("k2_n_per_m", STIFFNESS)?,
        c1_ns_per_m: model.required("c1_ns_per_m", DAMPING)?,
        c2_ns_per_m: model.required("c2_ns_per_m", DAMPING)?,
    };
    Ok((corner, m2_kg))
}

fn read_corner(mut table: Reader<'_>) -> Result<Corner, RigError> {
    let corner = Corner {
        m1_kg: table.required("m1_kg", MASS)?,
        k1_n_per_m: table.required("k1_n_per_m", STIFFNESS)?,
        c1_ns_per_m: table.required("c1_ns_per_m", DAMPING)?,
        k2_n_per_m: table.required("k2_n_per_m", STIFFNESS)?,
        c2_ns_per_m: table.required("c2_ns_per_m", DAMPING)?,
    };
    table.finish()?;
    Ok(corner)
}

/// The body of a half car (roll keys 0) or a full car.
fn read_body(model: &mut Reader<'_>, full_car: bool) -> Result<Body, RigError> {
    let mass_kg = model.required("body_mass_kg", MASS)?;
    let pitch_inertia_kg_m2 = model.required("pitch_inertia_kg_m2", INERTIA)?;
    let front_axle_m = model.required("front_axle_m", DISTANCE)?;
    let rear_axle_m = model.required("rear_axle_m", DISTANCE)?;
    let mut body = Body {
        mass_kg,
        pitch_inertia_kg_m2,
        roll_inertia_kg_m2: 0.0,
        front_axle_m,
        rear_axle_m,
        left_track_m: 0.0,
        right_track_m: 0.0,
    };
    if full_car {
        body.roll_inertia_kg_m2 = model.required("roll_inertia_kg_m2", INERTIA)?;
        body.left_track_m = model.required("left_track_m", DISTANCE)?;
        body.right_track_m = model.required("right_track_m", DISTANCE)?;
    }
    Ok(body)
}

/// The harvester before the drive is known: `bl_tm` may still have to be
/// derived from the generator constant and the rotor radius.
#[derive(Debug)]
pub(super) struct Coupling {
    pub harvester: Harvester,
    /// `generator_constant_vs_per_rad`, k_e, when it replaces `bl_tm`.
    pub generator_constant: Option<f64>,
}

fn read_harvester(table: &mut Reader<'_>, kind: DriveKind) -> Result<Coupling, RigError> {
    let choices = [
        ("direct", HARVESTER),
        ("double-speed", HARVESTER),
        ("indirect", HARVESTER_INDIRECT),
    ];
    table.only(harvester_keys(kind), "drive", &choices)?;
    let bl = table.number("bl_tm", FORCE_CONSTANT)?;
    let k_e = match kind {
        DriveKind::Indirect => table.number("generator_constant_vs_per_rad", FORCE_CONSTANT)?,
        _ => None,
    };
    let (bl_tm, generator_constant) = match (bl, k_e) {
        (Some(bl), None) => (bl.value, None),
        (Some(bl), Some(_)) if bl.origin.is_override() => (bl.value, None),
        (Some(bl), Some(k_e)) => {
            return Err(conflict(
                &k_e,
                &bl,
                "give bl_tm or the generator constant, not both",
            ));
        }
        (None, Some(k_e)) => (f64::NAN, Some(k_e.value)),
        (None, None) => {
            let alternative =
                (kind == DriveKind::Indirect).then_some("generator_constant_vs_per_rad");
            return Err(table.missing("bl_tm", alternative));
        }
    };
    let harvester = Harvester {
        bl_tm,
        coil_resistance_ohm: table.required("coil_resistance_ohm", RESISTANCE)?,
        coil_inductance_h: table.required("coil_inductance_h", INDUCTANCE)?,
        load_resistance_ohm: table.required("load_resistance_ohm", RESISTANCE)?,
    };
    Ok(Coupling {
        harvester,
        generator_constant,
    })
}

pub(super) fn conflict(later: &Number<'_>, earlier: &Number<'_>, rule: &'static str) -> RigError {
    RigError::Conflict {
        origin: later.origin.clone(),
        key: later.key.clone(),
        other: earlier.key.clone(),
        other_origin: Box::new(earlier.origin.clone()),
        rule,
    }
}

fn read_drive(
    table: &mut Reader<'_>,
    kind: DriveKind,
    coupling: Coupling,
) -> Result<(Drive, Harvester), RigError> {
    let choices = [
        ("direct", DIRECT),
        ("double-speed", DOUBLE_SPEED),
        ("indirect", INDIRECT),
    ];
    table.only(drive_keys(kind), "drive", &choices)?;
    match kind {
        DriveKind::Direct => Ok((read_direct(table)?, coupling.harvester)),
        DriveKind::DoubleSpeed => Ok((read_double_speed(table)?, coupling.harvester)),
        DriveKind::Indirect => super::indirect::read(table, coupling),
    }
}

fn read_direct(table: &mut Reader<'_>) -> Result<Drive, RigError> {
    Ok(Drive::Direct {
        magnet_mass_kg: table.optional("magnet_mass_kg", ADDED_MASS, 0.0)?,
        coil_mass_kg: table.optional("coil_mass_kg", ADDED_MASS, 0.0)?,
        mechanical_damping_ns_per_m: table.optional("mechanical_damping_ns_per_m", DAMPING, 0.0)?,
    })
}

fn read_double_speed(table: &mut Reader<'_>) -> Result<Drive, RigError> {
    let magnet_mass_kg = table.optional("magnet_mass_kg", ADDED_MASS, 0.0)?;
    let coil_mass_kg = table.optional("coil_mass_kg", ADDED_MASS, 0.0)?;
    let pinion_mass_kg = table.optional("pinion_mass_kg", ADDED_MASS, 0.0)?;
    let inertia = table.number("pinion_inertia_kg_m2", ADDED_INERTIA)?;
    let radius = table.number("pinion_radius_m", RADIUS)?;
    let pinion_radius_m = match (&inertia, radius) {
        (_, Some(r)) => r.value,
        (Some(j), None) if j.value > 0.0 => {
            return Err(RigError::Requires {
                origin: j.origin.clone(),
                key: j.key.clone(),
                needs: table.dotted("pinion_radius_m"),
                rule: "a pinion inertia acts through the pinion radius",
            });
        }
        _ => 1.0,
    };
    Ok(Drive::DoubleSpeed {
        magnet_mass_kg,
        coil_mass_kg,
        pinion_mass_kg,
        pinion_inertia_kg_m2: inertia.map_or(0.0, |j| j.value),
        pinion_radius_m,
        amplification: table.optional("amplification", RATIO, 1.0)?,
        mechanical_damping_ns_per_m: table.optional("mechanical_damping_ns_per_m", DAMPING, 0.0)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ANY_*` are written out (errors hold `&'static` key lists); they must
    /// be exactly the union of the per-choice lists.
    #[test]
    fn union_is_complete() {
        let cases: [(&[&str], &[&[&str]]); 3] = [
            (ANY_LAYOUT, &[QUARTER_CAR, HALF_CAR, FULL_CAR]),
            (ANY_DRIVE, &[DIRECT, DOUBLE_SPEED, INDIRECT]),
            (HARVESTER_INDIRECT, &[HARVESTER]),
        ];
        for (any, lists) in cases {
            for key in lists.iter().flat_map(|l| l.iter()) {
                assert!(any.contains(key), "{key} missing from the union");
            }
            for key in any {
                let listed = lists.iter().any(|l| l.contains(key));
                let extra = *key == "generator_constant_vs_per_rad";
                assert!(listed || extra, "{key} is in no list");
            }
            let mut sorted = any.to_vec();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), any.len(), "duplicates in {any:?}");
        }
        let components: Vec<&str> = MASS_COMPONENTS.iter().map(|(k, _)| *k).collect();
        for key in components.iter().chain(EFFICIENCIES) {
            assert!(INDIRECT.contains(key), "{key} not accepted by indirect");
        }
    }
}
