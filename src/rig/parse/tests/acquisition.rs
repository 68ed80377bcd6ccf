//! `[[channel]]` and `[source]` / `[[source]]`: full rigs to typed values,
//! and the message a user sees for each mistake.

use super::*;
use crate::rig::doc::Origin;
use crate::rig::{
    ByteOrder, CanSignal, Channel, ChannelMapping, DbcSelect, Delimiter, FieldRef, FileFormat,
    Multiplex, Pacing, SourceKind, SourceSpec, TimeUnit,
};
use std::path::PathBuf;

const BENCH: &str = "/tmp/x/rigs/bench.toml";

/// Two sources (serial, and CAN with a DBC) and a channel of each mapping
/// kind, appended to the quarter car (which ends on line 18).
const ACQUISITION: &str = r#"
[[source]]
kind = "serial"
port = "/dev/ttyACM0"
baud = 921600
delimiter = "comma"
header = true
time_field = "t_us"
time_unit = "us"

[[source]]
kind = "can"
name = "vehicle"
interface = "can0"
dbc = "../dbc/a.dbc"
fd = true

[[channel]]
name = "v_load"
quantity = "voltage"
unit = "V"
source = "serial"
field = 2
scale = 0.001
offset = -0.5
noise_rms = 0.002
resolution = 0.0005
description = "load voltage"

[[channel]]
name = "a_top"
quantity = "top_acceleration"
unit = "m/s^2"
field = "accel_z"
wav_channel = 1
full_scale = 156.9

[[channel]]
name = "stroke"
quantity = "relative_displacement"
unit = "m"
source = "vehicle"
dbc_signal = "Suspension.StrokeFL"

[[channel]]
name = "i_coil"
quantity = "current"
unit = "A"
source = "vehicle"
can = { id = 0x101, start_bit = 0, length = 16, byte_order = "little_endian", signed = true }

[[channel]]
name = "temp"
quantity = "temperature"
unit = "degC"
harvester = 0
can = { id = 0x18FF0001, start_bit = 7, length = 12, byte_order = "big_endian", mux_start_bit = 56, mux_length = 4, mux_value = 3 }
"#;

fn bench() -> String {
    format!("{QUARTER_CAR}{ACQUISITION}")
}

fn at(line: usize, column: usize) -> Origin {
    Origin::File {
        origin: BENCH.to_string(),
        line,
        column,
    }
}

/// The 1-based line of the `nth` (0-based) line of `text` equal to `line`.
fn line_of(text: &str, line: &str, nth: usize) -> usize {
    let mut found = text.lines().enumerate().filter(|(_, l)| *l == line);
    found.nth(nth).map(|(i, _)| i + 1).expect("line present")
}

fn bench_error(text: &str) -> String {
    match Rig::parse(text, BENCH, &[]) {
        Ok(rig) => panic!("expected an error, parsed {rig:?}"),
        Err(e) => e.to_string(),
    }
}

/// The quarter car with `extra` appended, as an error message.
fn error_after(extra: &str) -> String {
    error(&format!("{QUARTER_CAR}{extra}")).to_string()
}

const SIM_SOURCE: &str = "\n[source]\nkind = \"sim\"\nexcitation = \"sine:5Hz:1mm\"\n";

fn channel(body: &str) -> String {
    format!("\n[[channel]]\nname = \"v\"\nquantity = \"voltage\"\nunit = \"V\"\n{body}\n")
}

// ---- good files -------------------------------------------------------

#[test]
fn full_rig_sources_parse_to_typed_values_with_resolved_paths() {
    let text = bench();
    let rig = Rig::parse(&text, BENCH, &[]).unwrap_or_else(|e| panic!("{e}"));
    let serial = SourceSpec {
        name: "serial".into(),
        kind: SourceKind::Serial {
            port: "/dev/ttyACM0".into(),
            baud: 921_600,
            delimiter: Delimiter::Comma,
            header: true,
            time_field: Some(FieldRef::Name("t_us".into())),
            time_unit: TimeUnit::Us,
        },
        pacing: Pacing::Realtime,
        origin: at(line_of(&text, "[[source]]", 0), 1),
    };
    let can = SourceSpec {
        name: "vehicle".into(),
        kind: SourceKind::Can {
            interface: "can0".into(),
            // Joined, not normalised: `..` is kept as written.
            dbc: Some(PathBuf::from("/tmp/x/rigs/../dbc/a.dbc")),
            dbc_select: DbcSelect::None,
            fd: true,
        },
        pacing: Pacing::Realtime,
        origin: at(line_of(&text, "[[source]]", 1), 1),
    };
    assert_eq!(rig.sources, [serial, can]);
}

#[test]
fn full_rig_channels_parse_to_typed_values() {
    let text = bench();
    let rig = Rig::parse(&text, BENCH, &[]).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = rig.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["v_load", "a_top", "stroke", "i_coil", "temp"]);
    let v_load = Channel {
        name: "v_load".into(),
        quantity: "voltage".into(),
        unit: "V".into(),
        scale: 0.001,
        offset: -0.5,
        harvester: 0,
        description: "load voltage".into(),
        source: Some("serial".into()),
        noise_rms: 0.002,
        resolution: 0.0005,
        mapping: ChannelMapping {
            field: Some(FieldRef::Index(2)),
            ..ChannelMapping::default()
        },
        origin: at(line_of(&text, "[[channel]]", 0), 1),
    };
    assert_eq!(rig.channels[0], v_load);
    let a_top = &rig.channels[1];
    assert_eq!(
        (a_top.scale, a_top.offset, a_top.source.as_deref()),
        (1.0, 0.0, None)
    );
    assert_eq!((a_top.noise_rms, a_top.resolution), (0.0, 0.0));
    assert_eq!(a_top.description, "");
    let wav = ChannelMapping {
        field: Some(FieldRef::Name("accel_z".into())),
        wav_channel: Some(1),
        full_scale: Some(156.9),
        ..ChannelMapping::default()
    };
    assert_eq!(a_top.mapping, wav);
    assert_eq!(a_top.origin, at(line_of(&text, "[[channel]]", 1), 1));
    let stroke = &rig.channels[2].mapping;
    assert_eq!(stroke.dbc_signal.as_deref(), Some("Suspension.StrokeFL"));
    assert_eq!((stroke.field.as_ref(), stroke.can), (None, None));
}

#[test]
fn inline_can_signals_with_defaults_and_multiplexer() {
    let rig = Rig::parse(&bench(), BENCH, &[]).unwrap_or_else(|e| panic!("{e}"));
    let i_coil = CanSignal {
        id: 0x101,
        extended: false,
        start_bit: 0,
        length: 16,
        byte_order: ByteOrder::LittleEndian,
        signed: true,
        mux: None,
    };
    assert_eq!(rig.channels[3].mapping.can, Some(i_coil));
    let temp = CanSignal {
        id: 0x18FF_0001,
        extended: true,
        start_bit: 7,
        length: 12,
        byte_order: ByteOrder::BigEndian,
        signed: false,
        mux: Some(Multiplex {
            start_bit: 56,
            length: 4,
            value: 3,
        }),
    };
    assert_eq!(rig.channels[4].mapping.can, Some(temp));
    // A small id may still be sent in an extended frame.
    let text = channel(
        "can = { id = 0x101, extended = true, start_bit = 0, length = 8, byte_order = \"little_endian\" }",
    );
    let can = parse(&format!("{QUARTER_CAR}{text}")).channels[0]
        .mapping
        .can;
    assert_eq!(can.map(|c| (c.id, c.extended)), Some((0x101, true)));
}

#[test]
fn sim_source_defaults() {
    let rig = parse(&format!("{QUARTER_CAR}{SIM_SOURCE}"));
    let sim = SourceSpec {
        name: "sim".into(),
        kind: SourceKind::Sim {
            excitation: "sine:5Hz:1mm".into(),
            rate_hz: 1000.0,
            seed: 0,
        },
        pacing: Pacing::Realtime,
        origin: Origin::File {
            origin: "rigs/t.toml".into(),
            line: 20,
            column: 1,
        },
    };
    assert_eq!(rig.sources, [sim]);
    let text = format!("{QUARTER_CAR}{SIM_SOURCE}rate_hz = 250\nseed = 7\npacing = \"max\"\n");
    let SourceSpec { kind, pacing, .. } = &parse(&text).sources[0];
    let expected = SourceKind::Sim {
        excitation: "sine:5Hz:1mm".into(),
        rate_hz: 250.0,
        seed: 7,
    };
    assert_eq!((kind, *pacing), (&expected, Pacing::Max));
}

#[test]
fn file_source_format_from_extension_and_default_names() {
    let text = format!(
        "{QUARTER_CAR}\n[[source]]\nkind = \"file\"\npath = \"runs/a.CSV\"\n\
         \n[[source]]\nkind = \"file\"\npath = \"/data/can.log\"\ndbc = \"a.dbc\"\n\
         \n[[source]]\nkind = \"file\"\npath = \"runs/b.dat\"\nformat = \"wav\"\npacing = \"realtime\"\n"
    );
    let rig = parse(&text);
    let names: Vec<&str> = rig.sources.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["file", "file2", "file3"]);
    let csv = SourceKind::File {
        path: PathBuf::from("rigs/runs/a.CSV"),
        format: FileFormat::Csv,
        delimiter: Delimiter::Auto,
        time_field: FieldRef::Index(0),
        time_unit: TimeUnit::S,
        dbc: None,
        all_fields: false,
        dbc_select: DbcSelect::None,
    };
    assert_eq!(rig.sources[0].kind, csv);
    assert_eq!(rig.sources[0].pacing, Pacing::Max);
    let SourceKind::File {
        path, format, dbc, ..
    } = &rig.sources[1].kind
    else {
        panic!("not a file: {:?}", rig.sources[1])
    };
    assert_eq!(path, &PathBuf::from("/data/can.log"));
    assert_eq!(
        (*format, dbc.as_deref()),
        (FileFormat::Candump, Some("rigs/a.dbc".as_ref()))
    );
    let SourceKind::File { format, .. } = &rig.sources[2].kind else {
        panic!()
    };
    assert_eq!(
        (*format, rig.sources[2].pacing),
        (FileFormat::Wav, Pacing::Realtime)
    );
}

#[test]
fn built_in_rig_paths_stay_relative_to_the_current_directory() {
    let text = format!("{QUARTER_CAR}\n[source]\nkind = \"file\"\npath = \"runs/a.csv\"\n");
    let rig = Rig::parse(&text, "<built-in thesis-2dof-halbach>", &[]).unwrap();
    let SourceKind::File { path, .. } = &rig.sources[0].kind else {
        panic!()
    };
    assert_eq!(path, &PathBuf::from("runs/a.csv"));
}

#[test]
fn thesis_rig_with_acquisition_tables_keeps_its_values() {
    let thesis = include_str!("../../../../rigs/thesis-2dof-halbach.toml");
    let extra = format!(
        "{SIM_SOURCE}\n[[channel]]\nname = \"v_load\"\nquantity = \"voltage\"\nunit = \"V\"\n\
         noise_rms = 0.001\n\n[[channel]]\nname = \"a_top\"\nquantity = \"top_acceleration\"\n\
         unit = \"m/s^2\"\nsource = \"sim\"\n"
    );
    let origin = "<built-in thesis-2dof-halbach>";
    let plain = Rig::parse(thesis, origin, &[]).unwrap();
    let extended = Rig::parse(&format!("{thesis}{extra}"), origin, &[]).unwrap();
    assert_eq!(
        extended.model.as_ref().unwrap().layout,
        plain.model.as_ref().unwrap().layout
    );
    assert_eq!(
        extended.model.as_ref().unwrap().drive,
        plain.model.as_ref().unwrap().drive
    );
    assert_eq!(
        extended.model.as_ref().unwrap().harvester,
        plain.model.as_ref().unwrap().harvester
    );
    assert_eq!(extended.numeric_keys(), plain.numeric_keys());
    for key in plain.numeric_keys() {
        assert_eq!(extended.value(&key), plain.value(&key), "{key}");
    }
    assert_eq!(extended.value("model.m1_kg"), Some(3.99));
    assert_eq!((plain.channels.len(), plain.sources.len()), (0, 0));
    assert_eq!((extended.channels.len(), extended.sources.len()), (2, 1));
    assert_eq!(extended.channels[1].source.as_deref(), Some("sim"));
}

#[test]
fn set_reaches_a_lone_source_table_but_not_arrays() {
    let text = format!("{QUARTER_CAR}\n[source]\nkind = \"serial\"\nport = \"/dev/ttyUSB0\"\n");
    let rig = with(&text, &["source.port=/dev/ttyUSB1", "source.baud=9600"]);
    let SourceKind::Serial { port, baud, .. } = &rig.sources[0].kind else {
        panic!()
    };
    assert_eq!((port.as_str(), *baud), ("/dev/ttyUSB1", 9600));
    let message = error_with(&bench(), &["channel.scale=2"]);
    assert!(
        message.starts_with("--set channel.scale=2: `channel` is an array (rigs/t.toml:"),
        "{message}"
    );
}

#[test]
fn set_picks_an_array_source_by_name_or_index() {
    // The serial source has no `name`: it is `serial`, as `--source` says.
    let rig = with(
        &bench(),
        &[
            "source.serial.port=/dev/ttyUSB3",
            "source.vehicle.interface=can1",
            "source.0.baud=115200",
        ],
    );
    let SourceKind::Serial { port, baud, .. } = &rig.sources[0].kind else {
        panic!()
    };
    assert_eq!((port.as_str(), *baud), ("/dev/ttyUSB3", 115_200));
    let SourceKind::Can { interface, .. } = &rig.sources[1].kind else {
        panic!()
    };
    assert_eq!(interface, "can1");
    let text = format!("{QUARTER_CAR}\n[source]\nkind = \"serial\"\nport = \"/dev/ttyUSB0\"\n");
    for set in ["source.serial.port=/dev/ttyS1", "source.0.port=/dev/ttyS1"] {
        let rig = with(&text, &[set]);
        let SourceKind::Serial { port, .. } = &rig.sources[0].kind else {
            panic!()
        };
        assert_eq!(port, "/dev/ttyS1", "{set}");
    }
}

#[test]
fn set_on_a_source_array_without_a_name_lists_the_names() {
    for set in ["source.port=/dev/ttyUSB1", "source.2.port=/dev/ttyUSB1"] {
        let message = error_with(&bench(), &[set]);
        let (head, tail) = message.split_once(" (rigs/t.toml:").expect(&message);
        assert_eq!(head, format!("--set {set}: `source` is an array"));
        assert!(
            tail.ends_with(
                "): pick one of its 2 tables by name or index, e.g. `source.serial.port` \
                 or `source.0.port` (names: serial, vehicle)"
            ),
            "{message}"
        );
    }
    let message = error_with(&bench(), &["source.vehicle=x"]);
    assert_eq!(
        message,
        "--set source.vehicle=x: `source.vehicle` is a whole table: name a key inside it"
    );
}

// ---- mistakes ---------------------------------------------------------

#[test]
fn unknown_channel_key_has_hint() {
    let text = bench().replace("full_scale = 156.9", "full_scal = 156.9");
    let line = line_of(&text, "full_scal = 156.9", 0);
    assert_eq!(
        bench_error(&text),
        format!("{BENCH}:{line}:1: unknown key `channel[1].full_scal`; did you mean `full_scale`?")
    );
    let message = error_after(&channel("kind = \"serial\""));
    assert!(
        message.ends_with("unknown key `channel[0].kind`: it belongs in [source]"),
        "{message}"
    );
    let message = error_after(&channel(
        "can = { id = 1, start_bit = 0, length = 8, byte_order = \"little_endian\", scale = 2 }",
    ));
    assert!(
        message.ends_with("unknown key `channel[0].can.scale`: it belongs in [[channel]]"),
        "{message}"
    );
    let message = error_after(&channel("start_bit = 3"));
    assert!(
        message.ends_with("`channel[0].start_bit`: it belongs in a [[channel]]'s `can = { ... }`"),
        "{message}"
    );
}

#[test]
fn missing_quantity_names_the_channel_table() {
    let text = bench().replace("quantity = \"current\"\n", "");
    let line = line_of(&text, "[[channel]]", 3);
    assert_eq!(
        bench_error(&text),
        format!("{BENCH}:{line}:1: missing required key `channel[3].quantity` in [[channel]]")
    );
    let message = error_after(&channel(
        "can = { start_bit = 0, length = 8, byte_order = \"big_endian\" }",
    ));
    assert!(
        message.ends_with("missing required key `channel[0].can.id` in `channel[0].can`"),
        "{message}"
    );
}

#[test]
fn bad_byte_order_lists_accepted_values() {
    let text = bench().replace("\"little_endian\"", "\"little\"");
    let message = bench_error(&text);
    assert!(
        message.ends_with(
            "`channel[3].can.byte_order` = \"little\" is not one of \"little_endian\", \
             \"big_endian\"; did you mean `little_endian`?"
        ),
        "{message}"
    );
}

#[test]
fn can_ids_must_fit_their_frame_format() {
    let can = |id: &str| {
        channel(&format!(
            "can = {{ id = {id}, start_bit = 0, length = 8, byte_order = \"little_endian\" }}"
        ))
    };
    let line = QUARTER_CAR.lines().count() + 6;
    assert_eq!(
        error_after(&can("0x800, extended = false")),
        format!(
            "rigs/t.toml:{line}:14: `channel[0].can.id` = 2048 is impossible: 0x800 is too large \
             for a standard (11-bit) frame (extended = false), max 0x7FF"
        )
    );
    let message = error_after(&can("0x20000000"));
    assert!(
        message.ends_with("0x20000000 is too large for an extended (29-bit) frame, max 0x1FFFFFFF"),
        "{message}"
    );
    let message = error_after(&can("-1"));
    assert!(
        message.ends_with("a CAN id must be an integer in 0..=9007199254740992"),
        "{message}"
    );
}

#[test]
fn signals_must_fit_the_can_fd_payload() {
    let can = |rest: &str| channel(&format!("can = {{ id = 0x101, {rest} }}"));
    let message = error_after(&can(
        "start_bit = 500, length = 16, byte_order = \"little_endian\"",
    ));
    assert!(
        message.ends_with(
            "`channel[0].can.length` = 16 is impossible: start_bit 500 + length 16 = 516 bits, \
             past the 512-bit (64-byte) CAN FD payload"
        ),
        "{message}"
    );
    // Big-endian from byte 63 bit 0 (its MSB) runs into byte 64.
    let message = error_after(&can(
        "start_bit = 504, length = 2, byte_order = \"big_endian\"",
    ));
    assert!(
        message.ends_with(
            "a big-endian signal from start_bit 504 (its MSB) with length 2 ends in byte 64, \
             past the 64-byte CAN FD payload"
        ),
        "{message}"
    );
    // The same start bit little-endian fits.
    let fits = can("start_bit = 504, length = 8, byte_order = \"little_endian\"");
    assert_eq!(parse(&format!("{QUARTER_CAR}{fits}")).channels.len(), 1);
    let message = error_after(&can(
        "start_bit = 0, length = 65, byte_order = \"little_endian\"",
    ));
    assert!(
        message.ends_with("a signal length in bits must be an integer in 1..=64"),
        "{message}"
    );
}

#[test]
fn multiplexer_keys_come_in_threes_and_the_value_must_fit() {
    let can = |rest: &str| {
        channel(&format!(
            "can = {{ id = 0x101, start_bit = 8, length = 8, byte_order = \"little_endian\", {rest} }}"
        ))
    };
    let message = error_after(&can("mux_start_bit = 0, mux_value = 2"));
    assert!(
        message.ends_with(
            "`channel[0].can.mux_start_bit` needs `channel[0].can.mux_length` too: give \
             mux_start_bit, mux_length and mux_value together, or none"
        ),
        "{message}"
    );
    let message = error_after(&can("mux_start_bit = 0, mux_length = 4, mux_value = 16"));
    assert!(
        message.ends_with("`channel[0].can.mux_value` = 16 is impossible: it must fit in mux_length = 4 bits, max 15"),
        "{message}"
    );
}

#[test]
fn duplicate_channel_name_names_both_positions() {
    let text = bench().replace("name = \"stroke\"", "name = \"a_top\"");
    let first = line_of(&text, "name = \"a_top\"", 0);
    let second = line_of(&text, "name = \"a_top\"", 1);
    assert_eq!(
        bench_error(&text),
        format!(
            "{BENCH}:{second}:8: `channel[2].name` = \"a_top\" is already the name of \
             `channel[1].name` ({BENCH}:{first}:8): channel names must be unique"
        )
    );
}

#[test]
fn duplicate_source_names_explicit_or_defaulted() {
    let text = bench().replace("name = \"vehicle\"", "name = \"serial\"");
    let message = bench_error(&text);
    assert!(
        message.contains(
            "`source[1].name` = \"serial\" is already the name of `source[0].name` \
             (/tmp/x/rigs/bench.toml:20:1): source names must be unique"
        ),
        "{message}"
    );
    // A defaulted name is taken too; the table's position stands for it.
    let text = bench()
        .replace("name = \"vehicle\"\n", "")
        .replace("kind = \"serial\"\n", "kind = \"serial\"\nname = \"can\"\n");
    assert_eq!(
        bench_error(&text),
        format!(
            "{BENCH}:30:1: `source[1].name` = \"can\" is already the name of \
             `source[0].name` ({BENCH}:22:8): source names must be unique"
        )
    );
}

#[test]
fn key_of_another_source_kind_says_which_kind() {
    let text = bench().replace("fd = true", "fd = true\nbaud = 500000");
    let line = line_of(&text, "baud = 500000", 0);
    assert_eq!(
        bench_error(&text),
        format!("{BENCH}:{line}:1: unknown key `source[1].baud`: it needs kind = \"serial\"")
    );
    let message = error_after(&format!("{SIM_SOURCE}port = \"/dev/ttyUSB0\"\n"));
    assert!(
        message.ends_with("unknown key `source.port`: it needs kind = \"serial\""),
        "{message}"
    );
    let text = bench().replace("fd = true", "pacing = \"max\"");
    let message = bench_error(&text);
    assert!(
        message.ends_with(
            "unknown key `source[1].pacing`: it needs kind = \"file\" or kind = \"sim\""
        ),
        "{message}"
    );
    let wav = "\n[source]\nkind = \"file\"\npath = \"a.wav\"\ndelimiter = \"tab\"\n";
    let message = error_after(wav);
    assert!(
        message.ends_with("unknown key `source.delimiter`: it needs format = \"csv\""),
        "{message}"
    );
}

#[test]
fn unknown_kind_has_hint() {
    let text = bench().replace("kind = \"serial\"", "kind = \"seral\"");
    assert_eq!(
        bench_error(&text),
        format!(
            "{BENCH}:21:8: `source[0].kind` = \"seral\" is not one of \"serial\", \"can\", \
             \"file\", \"sim\"; did you mean `serial`?"
        )
    );
}

#[test]
fn unknown_file_format_lists_the_formats() {
    let message =
        error_after("\n[source]\nkind = \"file\"\npath = \"run.txt\"\nformat = \"xlsx\"\n");
    assert!(
        message.contains(
            "`source.format` = \"xlsx\" is not one of \"csv\", \"wav\", \"candump\", \"mcap\", \
             \"asc\", \"blf\", \"trc\", \"python-can-csv\""
        ),
        "{message}"
    );
}

#[test]
fn can_log_formats_by_name_extension_or_content() {
    let text = format!(
        "{QUARTER_CAR}\n[[source]]\nkind = \"file\"\npath = \"drive.txt\"\ndbc = \"car.dbc\"\n\
         \n[[source]]\nkind = \"file\"\npath = \"drive.log\"\nformat = \"asc\"\n\
         \n[[source]]\nkind = \"file\"\npath = \"d.BLF\"\n\
         \n[[source]]\nkind = \"file\"\npath = \"d.trc\"\n\
         \n[[source]]\nkind = \"file\"\npath = \"d.csv\"\nformat = \"python-can-csv\"\ndbc = \"car.dbc\"\n"
    );
    let rig = parse(&text);
    let formats: Vec<(FileFormat, bool)> = rig
        .sources
        .iter()
        .map(|s| match &s.kind {
            SourceKind::File { format, dbc, .. } => (*format, dbc.is_some()),
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(
        formats,
        [
            (FileFormat::Auto, true),
            (FileFormat::Asc, false),
            (FileFormat::Blf, false),
            (FileFormat::Trc, false),
            (FileFormat::PythonCanCsv, true),
        ]
    );
    let message =
        error_after("\n[source]\nkind = \"file\"\npath = \"d.asc\"\ntime_unit = \"ms\"\n");
    assert!(message.contains("time_unit"), "{message}");
}

#[test]
fn channel_source_must_name_a_source() {
    let text = bench().replace("source = \"vehicle\"\ndbc", "source = \"vehicel\"\ndbc");
    let line = line_of(&text, "source = \"vehicel\"", 0);
    assert_eq!(
        bench_error(&text),
        format!(
            "{BENCH}:{line}:10: `channel[2].source` = \"vehicel\" is not the name of a source; \
             sources: \"serial\", \"vehicle\"; did you mean `vehicle`?"
        )
    );
    // Without sources in the rig, the name is kept for the command line's.
    let rig = parse(&format!("{QUARTER_CAR}{}", channel("source = \"bench\"")));
    assert_eq!(rig.channels[0].source.as_deref(), Some("bench"));
}

#[test]
fn harvester_index_must_exist_in_the_layout() {
    let message = error_after(&channel("harvester = 1"));
    assert!(
        message.ends_with(
            "`channel[0].harvester` = 1 is impossible: a quarter-car rig has one harvester, index 0"
        ),
        "{message}"
    );
    let full = format!(
        "{}{}",
        body_car("full-car", FULL_BODY),
        channel("harvester = 4")
    );
    let message = error(&full).to_string();
    assert!(
        message.ends_with("a full-car rig has 4 harvesters, 0..=3"),
        "{message}"
    );
    let full = format!(
        "{}{}",
        body_car("full-car", FULL_BODY),
        channel("harvester = 3")
    );
    assert_eq!(parse(&full).channels[0].harvester, 3);
}

#[test]
fn channel_values_and_types_are_checked() {
    let cases = [
        (
            "scale = 0",
            "`channel[0].scale` = 0 is impossible: a scale factor must be nonzero",
        ),
        ("offset = inf", "an offset must be a finite number"),
        ("noise_rms = -0.1", "a noise level must be >= 0"),
        ("full_scale = 0", "a full-scale value must be > 0"),
        (
            "field = -1",
            "a field index must be an integer in 0..=9007199254740992",
        ),
        (
            "field = 1.5",
            "`channel[0].field` must be a 0-based field index or a non-empty header name, found float 1.5",
        ),
        (
            "wav_channel = \"left\"",
            "`channel[0].wav_channel` must be an integer, found string \"left\"",
        ),
        (
            "dbc_signal = \"Suspension\"",
            "`channel[0].dbc_signal` must be a string of the form \"Message.Signal\", found string \"Suspension\"",
        ),
        ("dbc_signal = \"A.B.C\"", "found string \"A.B.C\""),
        ("dbc_signal = \".B\"", "found string \".B\""),
        (
            "can = 3",
            "`channel[0].can` must be a table, found integer 3",
        ),
    ];
    for (line, expected) in cases {
        let message = error_after(&channel(line));
        assert!(message.ends_with(expected), "{line}: {message}");
    }
    let message = error_after("\n[channel]\nname = \"v\"\n");
    assert!(
        message.ends_with("`channel` must be an array of tables, found table"),
        "{message}"
    );
}

#[test]
fn source_values_are_checked() {
    let serial = "\n[source]\nkind = \"serial\"\nport = \"/dev/ttyUSB0\"\n";
    let cases = [
        (
            serial,
            "baud = 0",
            "a baud rate must be an integer in 1..=4000000",
        ),
        (
            serial,
            "header = \"yes\"",
            "`source.header` must be a boolean (true or false), found string \"yes\"",
        ),
        (
            serial,
            "time_unit = \"min\"",
            "is not one of \"s\", \"ms\", \"us\", \"ns\"",
        ),
        (SIM_SOURCE, "rate_hz = 0", RATE_RANGE),
        (SIM_SOURCE, "rate_hz = 1e-300", RATE_RANGE),
        (SIM_SOURCE, "rate_hz = 0.001", RATE_RANGE),
        (SIM_SOURCE, "rate_hz = 1e7", RATE_RANGE),
        (SIM_SOURCE, "rate_hz = 1e9", RATE_RANGE),
        (
            SIM_SOURCE,
            "rate_hz = nan",
            "a sample rate must be a finite number",
        ),
        (
            SIM_SOURCE,
            "pacing = \"fast\"",
            "is not one of \"realtime\", \"max\"",
        ),
    ];
    for (source, line, expected) in cases {
        let message = error_after(&format!("{source}{line}\n"));
        assert!(message.ends_with(expected), "{line}: {message}");
    }
    let message = error_after("\n[source]\nkind = \"serial\"\nport = \"\"\n");
    assert!(
        message.ends_with("`source.port` must be a non-empty string, found string \"\""),
        "{message}"
    );
    let message = error_after("\n[source]\nkind = \"can\"\n");
    assert_eq!(
        message,
        "rigs/t.toml:20:1: missing required key `source.interface` in [source]"
    );
}

/// The message for a simulated source's `rate_hz` outside 1 Hz ..= 1 MHz.
const RATE_RANGE: &str = "a sample rate must be between 1 and 1000000 Hz (below 1 Hz the \
    suspension's modes are not sampled; above 1 MHz is faster than any bench acquisition)";
