//! Rig parsing end to end: text and overrides in, `Rig` or the error a user
//! would see out.

use super::RigError;
use crate::rig::{Body, Corner, Drive, Harvester, Layout, Override, Rig};

mod acquisition;
mod errors;
mod logging;

const QUARTER_CAR: &str = r#"name = "thesis-2dof-halbach"
description = "2-DOF rig with a Halbach harvester"

[model]
layout = "quarter-car"
drive = "direct"
m1_kg = 3.99
m2_kg = 1.59
k1_n_per_m = 9188.0
k2_n_per_m = 8666
c1_ns_per_m = 12.0
c2_ns_per_m = 50.0

[harvester]
bl_tm = 2.8
coil_resistance_ohm = 10.0
coil_inductance_h = 0.00415
load_resistance_ohm = 10.0
"#;

const HARVESTER: &str = "
[harvester]
bl_tm = 2.8
coil_resistance_ohm = 10.0
coil_inductance_h = 0.00415
load_resistance_ohm = 10.0
";

const CORNERS: &str = "
[model.front]
m1_kg = 40.0
k1_n_per_m = 200000.0
c1_ns_per_m = 100.0
k2_n_per_m = 20000.0
c2_ns_per_m = 1500.0

[model.rear]
m1_kg = 35.0
k1_n_per_m = 190000.0
c1_ns_per_m = 90.0
k2_n_per_m = 18000.0
c2_ns_per_m = 1400.0
";

/// The indirect-drive rig of thesis Table 4.3, equivalent mass from its
/// components (eq 4.18).
const INDIRECT: &str = r#"name = "thesis-indirect"
[model]
layout = "quarter-car"
drive = "indirect"
m1_kg = 3.99
m2_kg = 1.59
k1_n_per_m = 9188.0
k2_n_per_m = 8666.0
c1_ns_per_m = 12.0
c2_ns_per_m = 50.0

[harvester]
bl_tm = 2.8
coil_resistance_ohm = 10.0
coil_inductance_h = 0.00415
load_resistance_ohm = 10.0

[drive]
gear_ratio = 22.6
rotor_radius_m = 0.01
equivalent_radius_m = 0.033
top_plate_mass_kg = 3.722
flywheel_inertia_kg_m2 = 6.65e-2
arm_inertia_kg_m2 = 1.92e-4
carrier_inertia_kg_m2 = 5.64e-7
planet_inertia_kg_m2 = 5.6e-7
planet_mass_kg = 0.049
planet_radius_m = 0.00925
generator_inertia_kg_m2 = 5.75e-6
sun_inertia_kg_m2 = 2.45e-7
efficiency_top_plate = 0.9
efficiency_gearbox = 0.8
efficiency_generator = 0.95
"#;

/// Eq 4.18 with the Table 4.3 numbers, by hand:
/// 3.722 + (0.0665 + 1.92e-4 + 5.64e-7 + 4 (5.6e-7 + 0.049 * 0.00925^2)) / 0.033^2
///       + (5.75e-6 + 2.45e-7) * 22.6^2 / 0.033^2
/// = 3.722 + 61.259480 + 2.811760 = 67.793240 kg.
const TABLE_4_3_EQUIVALENT_MASS_KG: f64 = 67.793_240;

/// G = 2.8 * 0.01 * 22.6 / 0.033 = 19.175758 V s/m, c_e = G^2 / 20 =
/// 18.385484 Ns/m, eta = 0.9 * 0.8 * 0.95 = 0.684:
/// c_L = 18.385484 * (1 / 0.684 - 1) = 8.493879 Ns/m.
const LOSS_DAMPING_NS_PER_M: f64 = 8.493_879;

fn parse(text: &str) -> Rig {
    Rig::parse(text, "rigs/t.toml", &[]).unwrap_or_else(|e| panic!("{e}"))
}

fn error(text: &str) -> RigError {
    match Rig::parse(text, "rigs/t.toml", &[]) {
        Ok(rig) => panic!("expected an error, parsed {rig:?}"),
        Err(e) => e,
    }
}

fn error_with(text: &str, sets: &[&str]) -> String {
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    match Rig::parse(text, "rigs/t.toml", &overrides) {
        Ok(rig) => panic!("expected an error, parsed {rig:?}"),
        Err(e) => e.to_string(),
    }
}

fn with(text: &str, sets: &[&str]) -> Rig {
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    Rig::parse(text, "rigs/t.toml", &overrides).unwrap_or_else(|e| panic!("{e}"))
}

/// `text` with the line starting `key =` replaced by `line` (or removed).
fn edit(text: &str, key: &str, line: Option<&str>) -> String {
    let prefix = format!("{key} =");
    assert!(text.lines().any(|l| l.starts_with(&prefix)), "no {key}");
    let lines = text.lines().filter_map(|l| match l.starts_with(&prefix) {
        true => line,
        false => Some(l),
    });
    lines.collect::<Vec<_>>().join("\n") + "\n"
}

fn close(actual: f64, expected: f64, tolerance: f64) {
    assert!(
        (actual - expected).abs() <= tolerance,
        "{actual} is not within {tolerance} of {expected}"
    );
}

fn body_car(layout: &str, body: &str) -> String {
    format!(
        "name = \"car\"\n[model]\nlayout = \"{layout}\"\ndrive = \"direct\"\n{body}\n{CORNERS}{HARVESTER}"
    )
}

const HALF_BODY: &str = "body_mass_kg = 600.0
pitch_inertia_kg_m2 = 900.0
front_axle_m = 1.2
rear_axle_m = 1.4";

const FULL_BODY: &str = "body_mass_kg = 1200.0
pitch_inertia_kg_m2 = 1800.0
roll_inertia_kg_m2 = 450.0
front_axle_m = 1.2
rear_axle_m = 1.4
left_track_m = 0.75
right_track_m = 0.76";

fn double_speed_rig() -> String {
    edit(QUARTER_CAR, "drive", Some("drive = \"double-speed\""))
        + "[drive]\nmagnet_mass_kg = 0.5\ncoil_mass_kg = 0.4\npinion_mass_kg = 0.1\n\
           pinion_inertia_kg_m2 = 2e-5\npinion_radius_m = 0.012\namplification = 1.5\n\
           mechanical_damping_ns_per_m = 32\n"
}

// ---- good files -------------------------------------------------------

#[test]
fn quarter_car_example_parses_to_typed_values() {
    let rig = parse(QUARTER_CAR);
    assert_eq!(rig.name, "thesis-2dof-halbach");
    assert_eq!(rig.description, "2-DOF rig with a Halbach harvester");
    let corner = Corner {
        m1_kg: 3.99,
        k1_n_per_m: 9188.0,
        c1_ns_per_m: 12.0,
        k2_n_per_m: 8666.0,
        c2_ns_per_m: 50.0,
    };
    assert_eq!(
        rig.model.as_ref().unwrap().layout,
        Layout::QuarterCar {
            corner,
            m2_kg: 1.59
        }
    );
    assert_eq!(
        rig.model.as_ref().unwrap().harvester,
        Harvester {
            bl_tm: 2.8,
            coil_resistance_ohm: 10.0,
            coil_inductance_h: 0.00415,
            load_resistance_ohm: 10.0,
        }
    );
    let no_extras = Drive::Direct {
        magnet_mass_kg: 0.0,
        coil_mass_kg: 0.0,
        mechanical_damping_ns_per_m: 0.0,
    };
    assert_eq!(rig.model.as_ref().unwrap().drive, no_extras);
    assert_eq!(rig.text, QUARTER_CAR);
    assert_eq!(rig.origin, "rigs/t.toml");
}

#[test]
fn description_defaults_to_empty() {
    let rig = parse(&edit(QUARTER_CAR, "description", None));
    assert_eq!(rig.description, "");
}

#[test]
fn half_car_has_no_roll() {
    let rig = parse(&body_car("half-car", HALF_BODY));
    let Layout::HalfCar { body, front, rear } = rig.model.as_ref().unwrap().layout else {
        panic!("not a half car: {:?}", rig.model.as_ref().unwrap().layout)
    };
    let expected = Body {
        mass_kg: 600.0,
        pitch_inertia_kg_m2: 900.0,
        roll_inertia_kg_m2: 0.0,
        front_axle_m: 1.2,
        rear_axle_m: 1.4,
        left_track_m: 0.0,
        right_track_m: 0.0,
    };
    assert_eq!(body, expected);
    assert_eq!(front.m1_kg, 40.0);
    assert_eq!(front.c2_ns_per_m, 1500.0);
    assert_eq!(rear.k1_n_per_m, 190000.0);
    assert_eq!(rear.k2_n_per_m, 18000.0);
}

#[test]
fn full_car_reads_roll_and_track() {
    let rig = parse(&body_car("full-car", FULL_BODY));
    let Layout::FullCar { body, front, rear } = rig.model.as_ref().unwrap().layout else {
        panic!("not a full car: {:?}", rig.model.as_ref().unwrap().layout)
    };
    assert_eq!(body.mass_kg, 1200.0);
    assert_eq!(body.roll_inertia_kg_m2, 450.0);
    assert_eq!(body.left_track_m, 0.75);
    assert_eq!(body.right_track_m, 0.76);
    assert_eq!(front.c1_ns_per_m, 100.0);
    assert_eq!(rear.c1_ns_per_m, 90.0);
}

#[test]
fn direct_drive_reads_its_table() {
    let text = edit(QUARTER_CAR, "drive", Some("drive = \"direct\""))
        + "[drive]\nmagnet_mass_kg = 0.3\ncoil_mass_kg = 0.2\nmechanical_damping_ns_per_m = 4\n";
    let expected = Drive::Direct {
        magnet_mass_kg: 0.3,
        coil_mass_kg: 0.2,
        mechanical_damping_ns_per_m: 4.0,
    };
    assert_eq!(parse(&text).model.as_ref().unwrap().drive, expected);
}

#[test]
fn double_speed_drive_defaults_and_values() {
    let base = edit(QUARTER_CAR, "drive", Some("drive = \"double-speed\""));
    let Drive::DoubleSpeed {
        pinion_radius_m,
        amplification,
        ..
    } = parse(&base).model.as_ref().unwrap().drive
    else {
        panic!("not double speed")
    };
    assert_eq!((pinion_radius_m, amplification), (1.0, 1.0));
    let text = double_speed_rig();
    let expected = Drive::DoubleSpeed {
        magnet_mass_kg: 0.5,
        coil_mass_kg: 0.4,
        pinion_mass_kg: 0.1,
        pinion_inertia_kg_m2: 2e-5,
        pinion_radius_m: 0.012,
        amplification: 1.5,
        mechanical_damping_ns_per_m: 32.0,
    };
    assert_eq!(parse(&text).model.as_ref().unwrap().drive, expected);
}

#[test]
fn pinion_inertia_needs_a_radius() {
    let text = edit(QUARTER_CAR, "drive", Some("drive = \"double-speed\""))
        + "[drive]\npinion_inertia_kg_m2 = 2e-5\n";
    let message = error(&text).to_string();
    assert_eq!(
        message,
        "rigs/t.toml:20:24: `drive.pinion_inertia_kg_m2` needs `drive.pinion_radius_m` too: \
         a pinion inertia acts through the pinion radius"
    );
}

#[test]
fn indirect_drive_equivalent_mass_from_table_4_3() {
    let rig = parse(INDIRECT);
    let Drive::Indirect {
        gear_ratio,
        rotor_radius_m,
        equivalent_radius_m,
        equivalent_mass_kg,
        loss_damping_ns_per_m,
    } = rig.model.as_ref().unwrap().drive
    else {
        panic!("not indirect: {:?}", rig.model.as_ref().unwrap().drive)
    };
    assert_eq!(
        (gear_ratio, rotor_radius_m, equivalent_radius_m),
        (22.6, 0.01, 0.033)
    );
    close(equivalent_mass_kg, TABLE_4_3_EQUIVALENT_MASS_KG, 1e-5);
    close(loss_damping_ns_per_m, LOSS_DAMPING_NS_PER_M, 1e-5);
}

#[test]
fn indirect_drive_with_given_mass_and_damping() {
    let mut text = INDIRECT[..INDIRECT.find("top_plate_mass_kg").unwrap()].to_string();
    text += "equivalent_mass_kg = 67.8\nloss_damping_ns_per_m = 8.5\n";
    let rig = parse(&text);
    assert_eq!(rig.value("drive.equivalent_mass_kg"), Some(67.8));
    assert_eq!(rig.value("drive.loss_damping_ns_per_m"), Some(8.5));
    // Neither form given: only the top plate would move, no losses.
    let bare = INDIRECT[..INDIRECT.find("top_plate_mass_kg").unwrap()].to_string();
    let rig = parse(&bare);
    assert_eq!(rig.value("drive.equivalent_mass_kg"), Some(0.0));
    assert_eq!(rig.value("drive.loss_damping_ns_per_m"), Some(0.0));
}

#[test]
fn generator_constant_gives_bl() {
    let text = edit(
        INDIRECT,
        "bl_tm",
        Some("generator_constant_vs_per_rad = 0.028"),
    );
    let rig = parse(&text);
    close(rig.model.as_ref().unwrap().harvester.bl_tm, 2.8, 1e-12);
    close(rig.value("harvester.bl_tm").unwrap(), 2.8, 1e-12);
    // The loss damping derives from the resolved bl.
    close(
        rig.value("drive.loss_damping_ns_per_m").unwrap(),
        LOSS_DAMPING_NS_PER_M,
        1e-5,
    );
}

// ---- overrides ------------------------------------------------------------

#[test]
fn numeric_override_wins_and_is_recorded() {
    let rig = with(QUARTER_CAR, &["harvester.bl_tm=86.8", "model.m1_kg=4"]);
    assert_eq!(rig.model.as_ref().unwrap().harvester.bl_tm, 86.8);
    assert_eq!(rig.value("model.m1_kg"), Some(4.0));
    assert_eq!(rig.overrides.len(), 2);
    assert_eq!(rig.overrides[0].key, "harvester.bl_tm");
}

#[test]
fn bare_word_override_is_a_string() {
    let rig = with(QUARTER_CAR, &["model.drive=double-speed", "name=bench 2"]);
    assert!(
        matches!(rig.model.as_ref().unwrap().drive, Drive::DoubleSpeed { .. }),
        "{:?}",
        rig.model.as_ref().unwrap().drive
    );
    assert_eq!(rig.name, "bench 2");
    let rig = with(QUARTER_CAR, &["description=\"quoted\""]);
    assert_eq!(rig.description, "quoted");
    // Switching drives through --set brings the new drive's required keys.
    let rig = with(
        QUARTER_CAR,
        &[
            "model.drive=indirect",
            "drive.gear_ratio=22.6",
            "drive.rotor_radius_m=0.01",
            "drive.equivalent_radius_m=0.033",
        ],
    );
    assert_eq!(rig.value("drive.gear_ratio"), Some(22.6));
}

#[test]
fn top_level_drive_override_points_at_model_drive() {
    let message = error_with(QUARTER_CAR, &["drive=indirect"]);
    assert_eq!(
        message,
        "--set drive=indirect: `drive` must be a table ([drive] holds the drive's \
         parameters; the drive kind is `model.drive`), found string \"indirect\""
    );
}

#[test]
fn unknown_key_via_override_has_hint() {
    assert_eq!(
        error_with(QUARTER_CAR, &["harvester.bl_t=3"]),
        "--set harvester.bl_t=3: unknown key `harvester.bl_t`; did you mean `bl_tm`?"
    );
    assert_eq!(
        error_with(QUARTER_CAR, &["drive.gear_ratio=3"]),
        "--set drive.gear_ratio=3: unknown key `drive.gear_ratio`: it needs drive = \"indirect\""
    );
    let message = error_with(QUARTER_CAR, &["modle.m1_kg=3"]);
    assert_eq!(
        message,
        "--set modle.m1_kg=3: unknown key `modle`; did you mean `model`?"
    );
}

#[test]
fn bad_value_via_override_names_the_argument() {
    assert_eq!(
        error_with(QUARTER_CAR, &["model.m1_kg=-1"]),
        "--set model.m1_kg=-1: `model.m1_kg` = -1 is impossible: a mass must be > 0"
    );
    assert_eq!(
        error_with(QUARTER_CAR, &["harvester.coil_resistance_ohm=ten"]),
        "--set harvester.coil_resistance_ohm=ten: `harvester.coil_resistance_ohm` must be a \
         number, found string \"ten\""
    );
    assert_eq!(
        error_with(QUARTER_CAR, &["model.layout=quartercar"]),
        "--set model.layout=quartercar: `model.layout` = \"quartercar\" is not one of \
         \"quarter-car\", \"half-car\", \"full-car\"; did you mean `quarter-car`?"
    );
    let message = error_with(QUARTER_CAR, &["name.first=x"]);
    assert_eq!(
        message,
        "--set name.first=x: `name` is a string (rigs/t.toml:1:8), not a table"
    );
}

#[test]
fn override_of_a_derived_key_replaces_its_components() {
    let rig = with(
        INDIRECT,
        &[
            "drive.equivalent_mass_kg=70",
            "drive.loss_damping_ns_per_m=3",
        ],
    );
    assert_eq!(rig.value("drive.equivalent_mass_kg"), Some(70.0));
    assert_eq!(rig.value("drive.loss_damping_ns_per_m"), Some(3.0));
    // A component from --set against a given mass in the file still conflicts.
    let mut given = INDIRECT[..INDIRECT.find("top_plate_mass_kg").unwrap()].to_string();
    given += "equivalent_mass_kg = 67.8\n";
    let message = error_with(&given, &["drive.top_plate_mass_kg=3"]);
    assert!(
        message
            .contains("conflicts with `drive.top_plate_mass_kg` (--set drive.top_plate_mass_kg=3)"),
        "{message}"
    );
}

#[test]
fn override_of_bl_replaces_the_generator_constant() {
    let text = edit(
        INDIRECT,
        "bl_tm",
        Some("generator_constant_vs_per_rad = 0.028"),
    );
    let rig = parse(&text).with_value("harvester.bl_tm", 3.0).unwrap();
    assert_eq!(rig.model.as_ref().unwrap().harvester.bl_tm, 3.0);
}

// ---- numeric keys ---------------------------------------------------------

#[test]
fn with_value_round_trips_every_numeric_key() {
    let rigs = [
        parse(QUARTER_CAR),
        parse(&body_car("half-car", HALF_BODY)),
        parse(&body_car("full-car", FULL_BODY)),
        parse(&double_speed_rig()),
        parse(INDIRECT),
    ];
    for rig in rigs {
        for key in rig.numeric_keys() {
            let old = rig
                .value(&key)
                .unwrap_or_else(|| panic!("{key} has no value"));
            let new = old * 1.25 + 0.5;
            let moved = rig
                .with_value(&key, new)
                .unwrap_or_else(|e| panic!("{key}: {e}"));
            assert_eq!(moved.value(&key), Some(new), "{key}");
            assert_eq!(moved.overrides.last().unwrap().key, key);
        }
    }
}

#[test]
fn numeric_keys_are_spelled_as_in_the_file() {
    let keys = parse(QUARTER_CAR).numeric_keys();
    let expected = [
        "model.m1_kg",
        "model.m2_kg",
        "model.k1_n_per_m",
        "model.k2_n_per_m",
        "model.c1_ns_per_m",
        "model.c2_ns_per_m",
        "harvester.bl_tm",
        "harvester.coil_resistance_ohm",
        "harvester.coil_inductance_h",
        "harvester.load_resistance_ohm",
        "drive.magnet_mass_kg",
        "drive.coil_mass_kg",
        "drive.mechanical_damping_ns_per_m",
    ];
    assert_eq!(keys, expected);
    let rig = parse(QUARTER_CAR);
    assert_eq!(rig.value("model.k2_n_per_m"), Some(8666.0));
    assert_eq!(rig.value("harvester.coil_inductance_h"), Some(0.00415));
    assert_eq!(rig.value("model.m3_kg"), None);
    assert_eq!(rig.value("m1_kg"), None);

    let full = parse(&body_car("full-car", FULL_BODY));
    let keys = full.numeric_keys();
    for key in [
        "model.roll_inertia_kg_m2",
        "model.front.m1_kg",
        "model.rear.k2_n_per_m",
    ] {
        assert!(keys.iter().any(|k| k == key), "{key} missing from {keys:?}");
    }
    assert_eq!(full.value("model.rear.k2_n_per_m"), Some(18000.0));
    assert_eq!(full.value("model.front.k2_n_per_m"), Some(20000.0));
    assert_eq!(full.value("model.left_track_m"), Some(0.75));
    let half = parse(&body_car("half-car", HALF_BODY));
    assert_eq!(half.value("model.roll_inertia_kg_m2"), None);
    assert_eq!(half.numeric_keys().len(), 4 + 10 + 4 + 3);
    let indirect = parse(INDIRECT);
    close(
        indirect.value("drive.equivalent_mass_kg").unwrap(),
        TABLE_4_3_EQUIVALENT_MASS_KG,
        1e-5,
    );
}

#[test]
fn with_value_rejects_impossible_values() {
    let rig = parse(QUARTER_CAR);
    let message = rig.with_value("model.m1_kg", -1.0).unwrap_err().to_string();
    assert_eq!(
        message,
        "--set model.m1_kg=-1.0: `model.m1_kg` = -1 is impossible: a mass must be > 0"
    );
    let message = rig
        .with_value("model.m1_kg", f64::NAN)
        .unwrap_err()
        .to_string();
    assert!(
        message.ends_with("a mass must be a finite number"),
        "{message}"
    );
    let message = rig
        .with_value("harvester.bl_t", 1.0)
        .unwrap_err()
        .to_string();
    assert!(message.ends_with("did you mean `bl_tm`?"), "{message}");
}

#[test]
fn io_error_names_the_path() {
    let path = std::path::Path::new("/nonexistent/rigscope/rig.toml");
    let message = Rig::load(path, &[]).unwrap_err().to_string();
    assert!(
        message.starts_with("cannot read rig file /nonexistent/rigscope/rig.toml: "),
        "{message}"
    );
}
