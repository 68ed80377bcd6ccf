//! What a user sees for each kind of mistake in a rig file: the exact
//! message, with origin, dotted key and the rule or hint.

use super::*;

#[test]
fn unknown_key_names_line_column_and_nearest_key() {
    let text = edit(QUARTER_CAR, "bl_tm", Some("bl_t = 2.8"));
    let err = error(&text);
    let RigError::UnknownKey {
        origin, suggestion, ..
    } = &err
    else {
        panic!("not an unknown key: {err}")
    };
    assert_eq!(origin.to_string(), "rigs/t.toml:15:1");
    assert_eq!(suggestion.as_deref(), Some("bl_tm"));
    assert_eq!(
        err.to_string(),
        "rigs/t.toml:15:1: unknown key `harvester.bl_t`; did you mean `bl_tm`?"
    );
}

#[test]
fn unknown_key_far_from_all_lists_accepted_keys() {
    let text = QUARTER_CAR.replace("m1_kg = 3.99", "m1_kg = 3.99\n  colour = \"red\"");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:8:3: unknown key `model.colour`; accepted keys here: layout, drive, \
         m1_kg, m2_kg, k1_n_per_m, k2_n_per_m, c1_ns_per_m, c2_ns_per_m, body_mass_kg, \
         pitch_inertia_kg_m2, front_axle_m, rear_axle_m, front, rear, roll_inertia_kg_m2, \
         left_track_m, right_track_m"
    );
}

#[test]
fn channel_and_source_tables_are_read() {
    let text = format!("{QUARTER_CAR}\n[[channel]]\nname = \"v\"\n");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:20:1: missing required key `channel[0].quantity` in [[channel]]"
    );
    let text = format!("{QUARTER_CAR}\n[source]\nname = \"bench\"\n");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:20:1: missing required key `source.kind` in [source]"
    );
}

#[test]
fn key_of_another_layout_says_which_layout() {
    let message = error(&body_car("half-car", &format!("{HALF_BODY}\nm2_kg = 1.0"))).to_string();
    assert_eq!(
        message,
        "rigs/t.toml:9:1: unknown key `model.m2_kg`: it needs layout = \"quarter-car\""
    );
    let message = error(&body_car("half-car", FULL_BODY)).to_string();
    assert!(
        message.ends_with("unknown key `model.roll_inertia_kg_m2`: it needs layout = \"full-car\""),
        "{message}"
    );
}

#[test]
fn key_of_another_drive_says_which_drive() {
    let text = format!("{QUARTER_CAR}[drive]\ngear_ratio = 22.6\n");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:20:1: unknown key `drive.gear_ratio`: it needs drive = \"indirect\""
    );
    let text = format!("{QUARTER_CAR}[drive]\npinion_mass_kg = 0.1\n");
    let message = error(&text).to_string();
    assert!(
        message.ends_with("it needs drive = \"double-speed\""),
        "{message}"
    );
    let text = format!("{INDIRECT}magnet_mass_kg = 0.1\n");
    let message = error(&text).to_string();
    assert!(
        message.ends_with("it needs drive = \"direct\" or drive = \"double-speed\""),
        "{message}"
    );
    let text = QUARTER_CAR.replace("bl_tm = 2.8", "generator_constant_vs_per_rad = 0.028");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:15:1: unknown key `harvester.generator_constant_vs_per_rad`: \
         it needs drive = \"indirect\""
    );
}

#[test]
fn missing_key_names_table_and_header_line() {
    let text = edit(QUARTER_CAR, "load_resistance_ohm", None);
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:14:1: missing required key `harvester.load_resistance_ohm` in [harvester]"
    );
    let text = edit(QUARTER_CAR, "name", None);
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml: missing required key `name` in the top level"
    );
    let text = edit(INDIRECT, "bl_tm", None);
    assert!(
        error(&text).to_string().ends_with(
            "missing required key `harvester.bl_tm` (or \
             `harvester.generator_constant_vs_per_rad`) in [harvester]"
        ),
        "{}",
        error(&text)
    );
}

#[test]
fn missing_table_lists_its_keys() {
    let text = &QUARTER_CAR[..QUARTER_CAR.find("[harvester]").unwrap()];
    assert_eq!(
        error(text).to_string(),
        "rigs/t.toml: missing required table [harvester] (keys: bl_tm, \
         coil_resistance_ohm, coil_inductance_h, load_resistance_ohm)"
    );
    let missing_rear = body_car("half-car", HALF_BODY);
    let missing_rear = missing_rear.replace("[model.rear]", "[model.rear_x]");
    let message = error(&missing_rear).to_string();
    assert!(
        message.contains("unknown key `model.rear_x`; did you mean `rear`?"),
        "{message}"
    );
    let text = QUARTER_CAR.replace("[model]", "[modle]");
    let message = error(&text).to_string();
    assert_eq!(
        message,
        "rigs/t.toml:4:2: unknown key `modle`; did you mean `model`?"
    );
}

#[test]
fn wrong_type_says_what_was_expected() {
    let text = edit(QUARTER_CAR, "m1_kg", Some("m1_kg = \"heavy\""));
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:7:9: `model.m1_kg` must be a number, found string \"heavy\""
    );
    let text = edit(QUARTER_CAR, "name", Some("name = 7"));
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:1:8: `name` must be a string, found integer 7"
    );
    let text = format!(
        "harvester = 3\n{}",
        &QUARTER_CAR[..QUARTER_CAR.find("[harvester]").unwrap()]
    );
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:1:13: `harvester` must be a table, found integer 3"
    );
}

#[test]
fn impossible_values_name_key_value_and_rule() {
    let cases = [
        (
            "m1_kg",
            "m1_kg = -3.99",
            "`model.m1_kg` = -3.99 is impossible: a mass must be > 0",
        ),
        (
            "m2_kg",
            "m2_kg = 0",
            "`model.m2_kg` = 0 is impossible: a mass must be > 0",
        ),
        ("k1_n_per_m", "k1_n_per_m = -1", "a stiffness must be >= 0"),
        (
            "c2_ns_per_m",
            "c2_ns_per_m = -50.0",
            "a damping coefficient must be >= 0",
        ),
        (
            "coil_resistance_ohm",
            "coil_resistance_ohm = 0.0",
            "`harvester.coil_resistance_ohm` = 0 is impossible: a resistance must be > 0",
        ),
        (
            "load_resistance_ohm",
            "load_resistance_ohm = -10",
            "a resistance must be > 0",
        ),
        (
            "coil_inductance_h",
            "coil_inductance_h = -1e-3",
            "an inductance must be >= 0",
        ),
        (
            "bl_tm",
            "bl_tm = nan",
            "`harvester.bl_tm` = NaN is impossible: a force or generator constant must be a finite number",
        ),
        ("m1_kg", "m1_kg = inf", "a mass must be a finite number"),
    ];
    for (key, line, expected) in cases {
        let message = error(&edit(QUARTER_CAR, key, Some(line))).to_string();
        assert!(message.ends_with(expected), "{line}: {message}");
        assert!(message.starts_with("rigs/t.toml:"), "{message}");
    }
    // Zero inductance and damping are allowed.
    let text = edit(
        QUARTER_CAR,
        "coil_inductance_h",
        Some("coil_inductance_h = 0"),
    );
    assert_eq!(
        parse(&text)
            .model
            .as_ref()
            .unwrap()
            .harvester
            .coil_inductance_h,
        0.0
    );
}

#[test]
fn impossible_drive_values() {
    let cases = [
        ("gear_ratio", "gear_ratio = 0", "a ratio must be > 0"),
        (
            "rotor_radius_m",
            "rotor_radius_m = -0.01",
            "a radius must be > 0",
        ),
        (
            "efficiency_gearbox",
            "efficiency_gearbox = 1.2",
            "an efficiency must be in (0, 1]",
        ),
        (
            "efficiency_generator",
            "efficiency_generator = 0",
            "an efficiency must be in (0, 1]",
        ),
        (
            "planet_mass_kg",
            "planet_mass_kg = -0.049",
            "a mass must be >= 0",
        ),
    ];
    for (key, line, expected) in cases {
        let message = error(&edit(INDIRECT, key, Some(line))).to_string();
        assert!(message.ends_with(expected), "{line}: {message}");
        assert!(message.contains(&format!("`drive.{key}`")), "{message}");
    }
}

#[test]
fn unknown_layout_lists_choices_with_hint() {
    let text = edit(QUARTER_CAR, "layout", Some("layout = \"quater-car\""));
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:5:10: `model.layout` = \"quater-car\" is not one of \"quarter-car\", \
         \"half-car\", \"full-car\"; did you mean `quarter-car`?"
    );
    let text = edit(QUARTER_CAR, "drive", Some("drive = \"belt\""));
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:6:9: `model.drive` = \"belt\" is not one of \"direct\", \
         \"double-speed\", \"indirect\""
    );
}

#[test]
fn both_forms_of_one_quantity_conflict() {
    let text = INDIRECT.replace("[drive]\n", "[drive]\nequivalent_mass_kg = 60\n");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:19:22: `drive.equivalent_mass_kg` conflicts with \
         `drive.top_plate_mass_kg` (rigs/t.toml:23:21): give equivalent_mass_kg or its \
         components (eq 4.18), not both"
    );
    let text = INDIRECT.replace("[drive]\n", "[drive]\nloss_damping_ns_per_m = 8\n");
    let message = error(&text).to_string();
    assert!(
        message.contains("conflicts with `drive.efficiency_top_plate`"),
        "{message}"
    );
    let text = INDIRECT.replace(
        "bl_tm = 2.8",
        "bl_tm = 2.8\ngeneratorconstant_vs_per_rad = 1",
    );
    let message = error(&text).to_string();
    assert!(
        message.ends_with("did you mean `generator_constant_vs_per_rad`?"),
        "{message}"
    );
    let text = INDIRECT.replace(
        "bl_tm = 2.8",
        "bl_tm = 2.8\ngenerator_constant_vs_per_rad = 1",
    );
    let message = error(&text).to_string();
    assert!(
        message.contains("conflicts with `harvester.bl_tm`"),
        "{message}"
    );
}

#[test]
fn efficiencies_come_in_threes() {
    let text = edit(INDIRECT, "efficiency_gearbox", None);
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:31:24: `drive.efficiency_top_plate` needs `drive.efficiency_gearbox` \
         too: give all three efficiencies or none"
    );
}

#[test]
fn toml_syntax_error_names_line() {
    let text = QUARTER_CAR.replace("m2_kg = 1.59", "m2_kg = = 1.59");
    let err = error(&text);
    assert!(matches!(err, RigError::Syntax { .. }), "{err}");
    let message = err.to_string();
    assert!(message.starts_with("rigs/t.toml:8:"), "{message}");
    assert!(message.contains("TOML syntax error"), "{message}");
    let message = error("name = \"x\"\nname = \"y\"\n").to_string();
    assert!(
        message.starts_with("rigs/t.toml:2:1: TOML syntax error: duplicate key"),
        "{message}"
    );
}

#[test]
fn key_in_the_wrong_table_says_where_it_belongs() {
    let text = QUARTER_CAR
        .replace("m2_kg = 1.59\n", "")
        .replace("bl_tm = 2.8", "bl_tm = 2.8\nm2_kg = 1.59");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:15:1: unknown key `harvester.m2_kg`: it belongs in [model]"
    );
    let text = QUARTER_CAR.replace("m2_kg = 1.59", "m2_kg = 1.59\nname = \"x\"");
    assert_eq!(
        error(&text).to_string(),
        "rigs/t.toml:9:1: unknown key `model.name`: it belongs at the top level"
    );
    let message = error_with(QUARTER_CAR, &["bl_tm=3"]);
    assert_eq!(
        message,
        "--set bl_tm=3: unknown key `bl_tm`: it belongs in [harvester]"
    );
}
