//! Tests of the decoder: the cross-check against cantools on the committed
//! fixture (tests/data/can, made by make_fixtures.py), start-up errors,
//! inline signals, and garbled logs.

use super::*;
use crate::acquire::can::candump::CandumpReader;
use crate::rig::{ByteOrder, CanSignal, ChannelMapping, Multiplex, Origin};

pub(crate) const FIXTURE_DBC: &str = include_str!("../../../tests/data/can/rig.dbc");
const FIXTURE_LOG: &str = include_str!("../../../tests/data/can/rig.log");
const FIXTURE_EXPECTED: &str = include_str!("../../../tests/data/can/expected.json");

fn channel(name: &str, dbc_signal: Option<&str>, can: Option<CanSignal>) -> Channel {
    Channel {
        name: name.to_string(),
        quantity: "voltage".into(),
        unit: "V".into(),
        scale: 1.0,
        offset: 0.0,
        harvester: 0,
        description: String::new(),
        source: None,
        noise_rms: 0.0,
        resolution: 0.0,
        mapping: ChannelMapping {
            dbc_signal: dbc_signal.map(str::to_string),
            can,
            ..ChannelMapping::default()
        },
        origin: Origin::File {
            origin: "rigs/test.toml".into(),
            line: 3,
            column: 1,
        },
    }
}

/// One channel per signal of the fixture DBC, named "Message.Signal".
pub(crate) fn all_fixture_channels() -> Vec<Channel> {
    let dbc = Dbc::parse(FIXTURE_DBC.as_bytes(), "rig.dbc").unwrap();
    dbc.messages
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(move |s| format!("{}.{}", m.name, s.name))
        })
        .map(|full| channel(&full, Some(&full), None))
        .collect()
}

/// (channel name, t_ns, value) in emission order.
type Values = Vec<(String, i64, f64)>;

/// Decodes a log.
fn decode_log<'a>(dec: &mut CanDecoder, log: &'a str) -> (Values, CandumpReader<&'a [u8]>) {
    let groups = dec.groups();
    let mut out = Vec::new();
    let mut reader = CandumpReader::new(log.as_bytes());
    while let Some(frame) = reader.next_frame().unwrap() {
        dec.decode(&frame, |g, t, row| {
            // The fixture's too-short frame (Shaker, 2 of 6 bytes) gives a
            // row with the signals that fit and NaN for the others;
            // cantools refuses the whole frame, so it is left out here.
            if row.iter().any(|v| v.is_nan()) {
                return;
            }
            for (c, v) in row.iter().enumerate() {
                out.push((groups[g].channels[c].name.clone(), t, *v));
            }
        });
    }
    (out, reader)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

#[test]
fn fixture_log_matches_cantools_value_for_value() {
    let expected: serde_json::Value = serde_json::from_str(FIXTURE_EXPECTED).unwrap();
    let mut dec = CanDecoder::new("can", &all_fixture_channels(), Some(FIXTURE_DBC)).unwrap();
    let (got, _) = decode_log(&mut dec, FIXTURE_LOG);
    let values = expected["values"].as_array().unwrap();
    // Same multiset of (signal, t) and, per signal, the same sequence.
    let mut by_signal: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    for (name, t, v) in &got {
        by_signal.entry(name.clone()).or_default().push((*t, *v));
    }
    let mut want: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    for e in values {
        let name = format!(
            "{}.{}",
            e["message"].as_str().unwrap(),
            e["signal"].as_str().unwrap()
        );
        let t = e["t_ns"].as_i64().unwrap();
        want.entry(name)
            .or_default()
            .push((t, e["value"].as_f64().unwrap()));
    }
    assert_eq!(got.len(), values.len());
    assert_eq!(
        by_signal.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>()
    );
    for (name, w) in &want {
        let g = &by_signal[name];
        assert_eq!(g.len(), w.len(), "{name}");
        for (i, ((tg, vg), (tw, vw))) in g.iter().zip(w).enumerate() {
            assert_eq!(tg, tw, "{name} row {i}");
            assert!(close(*vg, *vw), "{name} row {i}: {vg} vs cantools {vw}");
        }
    }
}

#[test]
fn fixture_counts_match_the_script() {
    let expected: serde_json::Value = serde_json::from_str(FIXTURE_EXPECTED).unwrap();
    let s = &expected["summary"];
    let mut dec = CanDecoder::new("can", &all_fixture_channels(), Some(FIXTURE_DBC)).unwrap();
    let (_, reader) = decode_log(&mut dec, FIXTURE_LOG);
    let st = dec.stats();
    assert_eq!(
        st.unknown_id_frames,
        s["unknown_id_frames"].as_u64().unwrap()
    );
    assert_eq!(st.unknown_ids.get(&0x7DF), Some(&4));
    assert_eq!(st.unknown_ids.get(&(0x0123_4567 | 0x8000_0000)), Some(&4));
    assert_eq!(st.remote_frames, s["remote_frames"].as_u64().unwrap());
    assert_eq!(st.error_frames, s["error_frames"].as_u64().unwrap());
    assert_eq!(st.bus_off, s["bus_off"].as_u64().unwrap());
    // The script's one too-short frame (Shaker, 2 of 6 bytes) decodes the
    // signal that fits (Voltage) and counts the three that do not.
    assert_eq!(s["too_short"].as_u64().unwrap(), 1);
    assert_eq!(st.too_short, 0);
    let broken: Vec<(&str, u64)> = st
        .broken_signals
        .iter()
        .map(|(k, v)| (k.as_str(), *v))
        .collect();
    assert_eq!(
        broken,
        [
            ("Shaker.Armed", 1),
            ("Shaker.Counter", 1),
            ("Shaker.TopAccel", 1)
        ]
    );
    let bad: Vec<u64> = reader.errors().iter().map(|e| e.line).collect();
    let want_bad: Vec<u64> = s["bad_lines"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(bad, want_bad);
    let oor: Vec<(String, u64)> = dec
        .out_of_range()
        .into_iter()
        .map(|(_, n, c)| (n, c))
        .collect();
    let want_oor: Vec<(String, u64)> = s["out_of_range"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect();
    assert_eq!(oor, want_oor);
}

#[test]
fn one_group_per_message_and_multiplexor_value() {
    let dec = CanDecoder::new("can", &all_fixture_channels(), Some(FIXTURE_DBC)).unwrap();
    let names: Vec<String> = dec.groups().into_iter().map(|g| g.name).collect();
    assert_eq!(
        names,
        [
            "can/Shaker",
            "can/Displacement",
            "can/Displacement/Page=0",
            "can/Displacement/Page=1",
            "can/HarvesterBlock",
            "can/StrutForce",
        ]
    );
    let g = &dec.groups()[3];
    let chans: Vec<&str> = g.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(chans, ["Displacement.BottomDisp", "Displacement.Relative"]);
    assert_eq!(g.channels[0].description, "DBC Displacement.BottomDisp [m]");
}

#[test]
fn rig_scale_and_offset_apply_on_top_of_the_dbc() {
    let mut ch = channel("v", Some("Shaker.Voltage"), None);
    ch.scale = 2.0;
    ch.offset = 1.0;
    let mut dec = CanDecoder::new("can", &[ch], Some(FIXTURE_DBC)).unwrap();
    // Voltage raw 0x2EE0 = 12000: 12000 * 0.001 - 5 = 7 V, then 2 * 7 + 1.
    let frame = CanFrame::classic(9, 0x100, false, &[0xE0, 0x2E, 0, 0, 0, 0]).unwrap();
    let mut rows = Vec::new();
    let outcome = dec.decode(&frame, |g, t, row| rows.push((g, t, row.to_vec())));
    assert_eq!(outcome, FrameOutcome::Decoded { rows: 1 });
    assert_eq!(rows.len(), 1);
    assert_eq!((rows[0].0, rows[0].1), (0, 9));
    assert!(close(rows[0].2[0], 15.0), "{:?}", rows[0]);
}

#[test]
fn unknown_dbc_signal_names_channel_origin_and_nearest() {
    let ch = channel("top_voltage", Some("Shaker.Voltge"), None);
    let e = CanDecoder::new("can", &[ch], Some(FIXTURE_DBC)).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("'top_voltage'"), "{text}");
    assert!(text.contains("rigs/test.toml:3:1"), "{text}");
    assert!(text.contains("nearest: Shaker.Voltage"), "{text}");
    let DecoderError::UnknownSignal { nearest, .. } = e else {
        panic!("{e:?}")
    };
    assert_eq!(nearest.len(), 3);
}

#[test]
fn start_up_errors_say_what_is_wrong() {
    let no_dot = channel("a", Some("ShakerVoltage"), None);
    assert!(matches!(
        CanDecoder::new("can", &[no_dot], Some(FIXTURE_DBC)),
        Err(DecoderError::BadSignalName { .. })
    ));
    let no_dbc = channel("a", Some("Shaker.Voltage"), None);
    assert!(matches!(
        CanDecoder::new("can", &[no_dbc], None),
        Err(DecoderError::NoDbc { .. })
    ));
    assert!(matches!(
        CanDecoder::new("can", &[], Some("BO_ nonsense")),
        Err(DecoderError::Dbc { .. })
    ));
    let long = channel(
        "a",
        None,
        Some(inline(0x10, 0, 65, ByteOrder::LittleEndian, false)),
    );
    let e = CanDecoder::new("can", &[long], None).unwrap_err();
    assert!(e.to_string().contains("length 65"), "{e}");
    let mut unmapped = channel("b", None, None);
    unmapped.source = Some("can".into());
    assert!(matches!(
        CanDecoder::new("can", &[unmapped.clone()], None),
        Err(DecoderError::NoMapping { .. })
    ));
    // A channel of another source, or with no CAN mapping and no source, is
    // not this decoder's business.
    unmapped.source = Some("serial".into());
    let other = channel("c", None, None);
    let dec = CanDecoder::new("can", &[unmapped, other], None).unwrap();
    assert_eq!(dec.group_count(), 0);
}

fn inline(id: u32, start_bit: u16, length: u16, byte_order: ByteOrder, signed: bool) -> CanSignal {
    CanSignal {
        id,
        extended: id > 0x7FF,
        start_bit,
        length,
        byte_order,
        signed,
        mux: None,
    }
}

#[test]
fn inline_signals_with_and_without_mux() {
    let le = channel(
        "le",
        None,
        Some(inline(0x101, 0, 16, ByteOrder::LittleEndian, true)),
    );
    let be = channel(
        "be",
        None,
        Some(inline(0x101, 23, 16, ByteOrder::BigEndian, false)),
    );
    let mut muxed = inline(0x102, 8, 8, ByteOrder::LittleEndian, false);
    muxed.mux = Some(Multiplex {
        start_bit: 0,
        length: 8,
        value: 3,
    });
    let mx = channel("mx", None, Some(muxed));
    let ext = channel(
        "ext",
        None,
        Some(inline(0x1ABC_DEF0, 0, 8, ByteOrder::LittleEndian, false)),
    );
    let mut dec = CanDecoder::new("bus", &[le, be, mx, ext], None).unwrap();
    let names: Vec<String> = dec.groups().into_iter().map(|g| g.name).collect();
    assert_eq!(names, ["bus/0x101", "bus/0x102/mux=3", "bus/0x1ABCDEF0"]);

    let mut rows = Vec::new();
    let f = CanFrame::classic(1, 0x101, false, &[0xFE, 0xFF, 0x12, 0x34]).unwrap();
    dec.decode(&f, |g, _, row| rows.push((g, row.to_vec())));
    assert_eq!(rows, vec![(0, vec![-2.0, 0x1234 as f64])]);

    rows.clear();
    let other_page = CanFrame::classic(2, 0x102, false, &[2, 77]).unwrap();
    assert_eq!(
        dec.decode(&other_page, |g, _, row| rows.push((g, row.to_vec()))),
        FrameOutcome::Decoded { rows: 0 }
    );
    let page = CanFrame::classic(3, 0x102, false, &[3, 77]).unwrap();
    dec.decode(&page, |g, _, row| rows.push((g, row.to_vec())));
    assert_eq!(rows, vec![(1, vec![77.0])]);
    assert_eq!(dec.stats().unmapped_mux, 1);

    // The same id as a standard frame is not the extended message.
    let std_id = CanFrame::classic(4, 0x7F0, false, &[1]).unwrap();
    assert_eq!(dec.decode(&std_id, |_, _, _| {}), FrameOutcome::UnknownId);
    let ext_f = CanFrame::classic(4, 0x1ABC_DEF0, true, &[42]).unwrap();
    dec.decode(&ext_f, |g, _, row| rows.push((g, row.to_vec())));
    assert_eq!(rows.last(), Some(&(2, vec![42.0])));
}

#[test]
fn float_signals_from_sig_valtype() {
    let dbc = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: A\n\nBO_ 16 F: 8 A\n SG_ X : 0|32@1- (1,0) [0|0] \"\" A\n SG_ Y : 32|32@1- (2,1) [0|0] \"\" A\n\nSIG_VALTYPE_ 16 X : 1;\nSIG_VALTYPE_ 16 Y : 1;\n";
    let chans = [
        channel("x", Some("F.X"), None),
        channel("y", Some("F.Y"), None),
    ];
    let mut dec = CanDecoder::new("can", &chans, Some(dbc)).unwrap();
    let mut data = [0u8; 8];
    data[..4].copy_from_slice(&1.5f32.to_le_bytes());
    data[4..].copy_from_slice(&(-0.25f32).to_le_bytes());
    let mut got = Vec::new();
    dec.decode(
        &CanFrame::classic(0, 16, false, &data).unwrap(),
        |_, _, row| got = row.to_vec(),
    );
    assert_eq!(got, vec![1.5, 0.5]);
}

/// Bit flips, truncations and byte swaps of the fixture's lines, seeded;
/// parsing and decoding must never panic, and every line must be either a
/// frame or a counted bad line.
#[test]
fn garbled_logs_never_panic() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut dec = CanDecoder::new("can", &all_fixture_channels(), Some(FIXTURE_DBC)).unwrap();
    let lines: Vec<&[u8]> = FIXTURE_LOG.as_bytes().split(|&b| b == b'\n').collect();
    for round in 0..300 {
        let mut log = Vec::new();
        for line in &lines {
            let mut l = line.to_vec();
            match rng.random_range(0..4) {
                0 if !l.is_empty() => {
                    let i = rng.random_range(0..l.len());
                    l[i] ^= 1 << rng.random_range(0..8);
                }
                1 => l.truncate(rng.random_range(0..=l.len())),
                2 if l.len() > 1 => {
                    let (i, j) = (rng.random_range(0..l.len()), rng.random_range(0..l.len()));
                    l.swap(i, j);
                }
                _ => {}
            }
            log.extend_from_slice(&l);
            log.push(b'\n');
        }
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut reader = CandumpReader::new(&log[..]);
            let mut frames = 0u64;
            while let Some(f) = reader.next_frame().unwrap() {
                frames += 1;
                dec.decode(&f, |_, _, row| assert!(!row.is_empty()));
            }
            (frames, reader.bad_lines(), reader.lines())
        }));
        let (frames, bad, read) = result.unwrap_or_else(|_| panic!("panic in round {round}"));
        let blank = log
            .split(|&b| b == b'\n')
            .filter(|l| l.iter().all(u8::is_ascii_whitespace))
            .count() as u64;
        // The final split piece after the last newline is not a line.
        assert_eq!(frames + bad + blank - 1, read, "round {round}");
    }
}
