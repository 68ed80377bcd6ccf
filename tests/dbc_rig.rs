//! Rig files that take their CAN channels from a DBC: `signals = "all"` and
//! `messages = [...]` on a CAN source, next to `[[channel]]` tables that
//! win for the signals they map; `unit` optional with a `dbc_signal`.

use rigscope::acquire::can::dbc::Dbc;
use rigscope::acquire::can::{CanDecoder, CanFrame};
use rigscope::rig::{DbcSelect, Rig, SourceKind};

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/corpus");

const MODEL: &str = r#"name = "bus"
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

fn rig(extra: &str) -> Result<Rig, String> {
    Rig::parse(&format!("{MODEL}{extra}"), "rigs/bus.toml", &[]).map_err(|e| e.to_string())
}

fn select(rig: &Rig) -> DbcSelect {
    match &rig.sources[0].kind {
        SourceKind::Can { dbc_select, .. } | SourceKind::File { dbc_select, .. } => {
            dbc_select.clone()
        }
        other => panic!("{other:?}"),
    }
}

fn dbc(name: &str) -> Dbc {
    let bytes = std::fs::read(format!("{CORPUS}/cantools/dbc/{name}")).unwrap();
    Dbc::parse(&bytes, name).unwrap()
}

#[test]
fn signals_all_and_messages_are_read_from_the_source() {
    let r = rig(
        "[[source]]\nkind = \"can\"\ninterface = \"can0\"\ndbc = \"abs.dbc\"\nsignals = \"all\"\n",
    )
    .unwrap();
    assert!(matches!(select(&r), DbcSelect::All { .. }));
    let r = rig(
        "[[source]]\nkind = \"file\"\npath = \"x.log\"\ndbc = \"abs.dbc\"\nmessages = [\"BREMSE_33\", \"0x140\"]\n",
    )
    .unwrap();
    match select(&r) {
        DbcSelect::Messages { names, origin } => {
            assert_eq!(names, ["BREMSE_33", "0x140"]);
            assert!(origin.to_string().starts_with("rigs/bus.toml:"), "{origin}");
        }
        other => panic!("{other:?}"),
    }
    let e =
        rig("[[source]]\nkind = \"can\"\ninterface = \"can0\"\nsignals = \"some\"\n").unwrap_err();
    assert!(e.contains("rigs/bus.toml:") && e.contains("signals"), "{e}");
    let e = rig(
        "[[source]]\nkind = \"can\"\ninterface = \"can0\"\nsignals = \"all\"\nmessages = [\"A\"]\n",
    )
    .unwrap_err();
    assert!(
        e.contains("rigs/bus.toml:") && e.contains("messages"),
        "{e}"
    );
    let e = rig("[[source]]\nkind = \"can\"\ninterface = \"can0\"\nmessages = []\n").unwrap_err();
    assert!(e.contains("messages"), "{e}");
    // CSV files take no DBC keys.
    let e = rig("[[source]]\nkind = \"file\"\npath = \"x.csv\"\nsignals = \"all\"\n").unwrap_err();
    assert!(e.contains("signals"), "{e}");
}

#[test]
fn unit_is_optional_with_a_dbc_signal_only() {
    let r = rig(
        "[[source]]\nkind = \"can\"\ninterface = \"can0\"\n\
         [[channel]]\nname = \"t\"\nquantity = \"temperature\"\ndbc_signal = \"ExampleMessage.Temperature\"\n",
    )
    .unwrap();
    assert_eq!(r.channels[0].unit, "");
    let dec = CanDecoder::with_dbc(
        "can",
        &r.channels,
        Some(&dbc("motohawk.dbc")),
        &DbcSelect::None,
    )
    .unwrap();
    assert_eq!(dec.groups()[0].channels[0].unit, "degK");
    let e = rig("[[channel]]\nname = \"t\"\nquantity = \"temperature\"\nfield = 1\n").unwrap_err();
    assert!(e.contains("unit"), "{e}");
}

#[test]
fn explicit_channels_win_over_the_selection() {
    let r = rig(
        "[[source]]\nkind = \"can\"\ninterface = \"can0\"\nsignals = \"all\"\n\
         [[channel]]\nname = \"body_temp\"\nquantity = \"temperature\"\nunit = \"K\"\n\
         dbc_signal = \"ExampleMessage.Temperature\"\n",
    )
    .unwrap();
    let dec =
        CanDecoder::with_dbc("can", &r.channels, Some(&dbc("motohawk.dbc")), &select(&r)).unwrap();
    let groups = dec.groups();
    assert_eq!(groups.len(), 1);
    let names: Vec<&str> = groups[0].channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "body_temp",
            "ExampleMessage.AverageRadius",
            "ExampleMessage.Enable"
        ]
    );
    let radius = &groups[0].channels[1];
    assert_eq!(
        (radius.quantity.as_str(), radius.unit.as_str()),
        ("signal", "m")
    );
    // One frame decodes every channel of the message.
    let mut f = CanFrame {
        id: 496,
        len: 8,
        ..CanFrame::default()
    };
    f.data[..8].copy_from_slice(&[0xC0, 0x06, 0xE0, 0, 0, 0, 0, 0]);
    let mut dec = dec;
    let mut row = Vec::new();
    dec.decode(&f, |_, _, r| row = r.to_vec());
    assert_eq!(row.len(), 3);
    assert_eq!(row[2], 1.0);
}

#[test]
fn messages_by_name_and_id_and_unknown_ones_named() {
    let abs = dbc("abs.dbc");
    let select = |names: &[&str]| {
        let r = rig(&format!(
            "[[source]]\nkind = \"can\"\ninterface = \"can0\"\nmessages = [{}]\n",
            names
                .iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>()
                .join(", ")
        ))
        .unwrap();
        self::select(&r)
    };
    let dec =
        CanDecoder::with_dbc("can", &[], Some(&abs), &select(&["BREMSE_33", "0x70"])).unwrap();
    let groups: Vec<String> = dec.groups().into_iter().map(|g| g.name).collect();
    assert_eq!(groups, ["can/MM5_10_TX1", "can/BREMSE_33"]);
    let e = CanDecoder::with_dbc("can", &[], Some(&abs), &select(&["BREMSE_3"])).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("rigs/bus.toml:") && msg.contains("BREMSE_3"),
        "{msg}"
    );
    let e = CanDecoder::with_dbc("can", &[], None, &select(&["BREMSE_33"])).unwrap_err();
    assert!(e.to_string().contains("no `dbc`"), "{e}");
}

#[test]
fn a_462_signal_vehicle_dbc_is_a_rig_of_a_few_lines() {
    let vehicle = dbc("vehicle.dbc");
    let total: usize = vehicle.messages.iter().map(|m| m.signals.len()).sum();
    let r = rig("[[source]]\nkind = \"file\"\npath = \"drive.log\"\ndbc = \"vehicle.dbc\"\nsignals = \"all\"\n")
        .unwrap();
    let dec = CanDecoder::with_dbc("can", &r.channels, Some(&vehicle), &select(&r)).unwrap();
    let channels: usize = dec.groups().iter().map(|g| g.channels.len()).sum();
    assert_eq!(channels + dec.skipped_signals().len(), total);
    assert_eq!(total, 462);
}
