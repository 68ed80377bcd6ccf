//! Rigs that only log: no `[model]`, no `[harvester]`.

use super::{HARVESTER, QUARTER_CAR, error, parse};
use crate::rig::Rig;

const LOGGER: &str = r#"name = "bus"

[[source]]
kind = "file"
path = "bus.log"
format = "candump"

[[channel]]
name = "v"
quantity = "voltage"
unit = "V"
can = { id = 0x100, start_bit = 0, length = 16, byte_order = "little_endian" }
"#;

#[test]
fn a_rig_without_model_and_harvester_parses() {
    let rig = parse(LOGGER);
    assert_eq!(rig.model, None);
    assert_eq!(rig.channels.len(), 1);
    assert_eq!(rig.sources.len(), 1);
    assert_eq!(rig.load_resistance_ohm(), None);
    assert!(rig.numeric_keys().is_empty());
    assert_eq!(rig.value("harvester.bl_tm"), None);
}

#[test]
fn asking_a_logging_rig_for_its_model_names_the_tables() {
    let rig = parse(LOGGER);
    let message = rig.model_for("frf").unwrap_err().to_string();
    assert!(
        message.starts_with("rig rigs/t.toml has no [model] table: frf needs the mechanics"),
        "{message}"
    );
    assert!(message.contains("[harvester]"), "{message}");
    assert!(
        message.contains("rigs/thesis-2dof-halbach.toml"),
        "{message}"
    );
    let model = crate::model::Model::from_rig(&rig).unwrap_err().to_string();
    assert!(model.contains("has no [model] table"), "{model}");
}

#[test]
fn a_name_and_channels_are_enough() {
    let rig = parse(
        "name = \"x\"\n\n[[channel]]\nname = \"t\"\nquantity = \"temperature\"\nunit = \"degC\"\nfield = 1\n",
    );
    assert!(rig.model.is_none());
    assert!(rig.sources.is_empty());
}

#[test]
fn a_harvester_without_a_model_is_an_error() {
    let text = format!("{LOGGER}{HARVESTER}");
    let message = error(&text).to_string();
    assert!(
        message.starts_with("rigs/t.toml: missing required table [model]"),
        "{message}"
    );
}

#[test]
fn a_model_without_a_harvester_is_still_an_error() {
    let text = &QUARTER_CAR[..QUARTER_CAR.find("[harvester]").unwrap()];
    let message = error(text).to_string();
    assert!(
        message.contains("missing required table [harvester]"),
        "{message}"
    );
}

#[test]
fn channel_harvester_indices_need_a_model() {
    let text = LOGGER.replace("unit = \"V\"", "unit = \"V\"\nharvester = 1");
    let message = error(&text).to_string();
    assert!(message.contains("without a [model] table"), "{message}");
    let zero = LOGGER.replace("unit = \"V\"", "unit = \"V\"\nharvester = 0");
    assert_eq!(parse(&zero).channels[0].harvester, 0);
}

#[test]
fn the_shipped_logging_rig_parses() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/can-logger.toml");
    let rig = Rig::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(rig.model.is_none());
    assert_eq!(rig.channels.len(), 3);
}
