//! Every public corpus DBC (tests/data/corpus/cantools/dbc, opendbc) read
//! by rigscope's DBC reader and decoded by `CanDecoder` with `signals =
//! "all"`, compared value for value with cantools on the frames that
//! tests/data/corpus/expected/make_dbc_expected.py generated: the same set
//! of signals per frame, integers exact, other values within 1e-12
//! relative. A file cantools refuses must give an error naming the file and
//! a line.

use std::collections::BTreeMap;
use std::path::Path;

use rigscope::acquire::can::dbc::Dbc;
use rigscope::acquire::can::{CanDecoder, CanFrame};
use rigscope::rig::{DbcSelect, Origin};

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/corpus");

fn all() -> DbcSelect {
    DbcSelect::All {
        origin: Origin::Override {
            argument: "signals=all".into(),
        },
    }
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).unwrap())
        .collect()
}

fn frame(id: u32, extended: bool, data: &[u8]) -> CanFrame {
    let mut f = CanFrame {
        id,
        extended,
        fd: data.len() > 8,
        ..CanFrame::default()
    };
    f.data[..data.len()].copy_from_slice(data);
    f.len = data.len() as u8;
    f
}

fn same(got: f64, want: &serde_json::Value) -> bool {
    match want {
        serde_json::Value::String(s) if s == "nan" => got.is_nan(),
        serde_json::Value::String(s) if s == "inf" => got == f64::INFINITY,
        serde_json::Value::String(s) if s == "-inf" => got == f64::NEG_INFINITY,
        v if v.is_i64() || v.is_u64() => {
            // Exact for integers (as f64: integers beyond 2^53 round once).
            let w = v.as_f64().unwrap();
            got == w
        }
        v => {
            let w = v.as_f64().unwrap();
            got == w || (got - w).abs() <= 1e-12 * got.abs().max(w.abs())
        }
    }
}

#[derive(Default, Debug)]
struct Tally {
    files: usize,
    parsed_and_matched: usize,
    refused_by_both: usize,
    frames: usize,
    frames_cantools_refused: usize,
    values: usize,
}

/// Checks one expectation file; the mismatches, if any.
fn check(expected: &serde_json::Value, tally: &mut Tally) -> Vec<String> {
    let file = expected["file"].as_str().unwrap();
    let bytes = std::fs::read(Path::new(CORPUS).join(file)).unwrap();
    let parsed = Dbc::parse(&bytes, file);
    let mut problems = Vec::new();
    if let Some(why) = expected["cantools_error"].as_str() {
        match parsed {
            Err(e) => {
                let msg = e.to_string();
                if !msg.starts_with(&format!("{file}:{}", e.line())) {
                    problems.push(format!("{file}: error without file and line: {msg}"));
                }
                tally.refused_by_both += 1;
            }
            Ok(_) => problems.push(format!("{file}: parsed, but cantools refuses it: {why}")),
        }
        return problems;
    }
    let dbc = match parsed {
        Ok(dbc) => dbc,
        Err(e) => return vec![format!("{file}: cantools reads it, we do not: {e}")],
    };
    let mut dec = CanDecoder::with_dbc("can", &[], Some(&dbc), &all()).unwrap();
    let groups = dec.groups();
    for (i, f) in expected["frames"].as_array().unwrap().iter().enumerate() {
        tally.frames += 1;
        let Some(want) = f["signals"].as_object() else {
            tally.frames_cantools_refused += 1;
            continue;
        };
        let data = hex(f["data"].as_str().unwrap());
        let id = f["id"].as_u64().unwrap() as u32;
        let mut got: BTreeMap<String, f64> = BTreeMap::new();
        dec.decode(
            &frame(id, f["extended"].as_bool().unwrap(), &data),
            |g, _, row| {
                for (c, v) in row.iter().enumerate() {
                    if !v.is_nan() {
                        got.insert(groups[g].channels[c].name.clone(), *v);
                    }
                }
            },
        );
        let want_present: Vec<&String> = want
            .iter()
            .filter(|(_, v)| v.as_str() != Some("nan"))
            .map(|(k, _)| k)
            .collect();
        let got_names: Vec<&String> = got.keys().collect();
        if want_present != got_names {
            problems.push(format!(
                "{file} frame {i} (id 0x{id:X}): signals {got_names:?}, cantools {want_present:?}"
            ));
            continue;
        }
        for (name, w) in want {
            tally.values += 1;
            let g = got.get(name).copied().unwrap_or(f64::NAN);
            if !same(g, w) {
                problems.push(format!("{file} frame {i}: {name} = {g}, cantools {w}"));
            }
        }
    }
    if problems.is_empty() {
        tally.parsed_and_matched += 1;
    }
    problems
}

#[test]
fn corpus_dbcs_decode_as_cantools_decodes_them() {
    let dir = Path::new(CORPUS).join("expected/dbc");
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    let mut tally = Tally::default();
    let mut problems = Vec::new();
    for p in &paths {
        let expected: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        tally.files += 1;
        problems.extend(check(&expected, &mut tally));
    }
    eprintln!("{tally:?}");
    assert!(tally.files >= 90, "{tally:?}");
    assert!(
        problems.is_empty(),
        "{} problems, first: {:#?}",
        problems.len(),
        &problems[..problems.len().min(15)]
    );
    assert_eq!(
        tally.parsed_and_matched + tally.refused_by_both,
        tally.files
    );
}

#[test]
fn a_signal_past_the_frame_is_counted_and_the_rest_decoded() {
    // bad_message_length.dbc: Signal1 at bit 8 of a 1-byte message.
    let bytes = std::fs::read(format!("{CORPUS}/cantools/dbc/bad_message_length.dbc")).unwrap();
    let mut text = String::from_utf8(bytes).unwrap();
    text.push_str("\nBO_ 2 Two: 1 Vector__XXX\n SG_ A : 0|4@1+ (1,0) [0|0] \"\" X\n SG_ B : 4|12@1+ (1,0) [0|0] \"\" X\n");
    let dbc = Dbc::parse(text.as_bytes(), "bad_message_length.dbc").unwrap();
    let mut dec = CanDecoder::with_dbc("can", &[], Some(&dbc), &all()).unwrap();
    let groups = dec.groups();
    let mut rows = Vec::new();
    dec.decode(&frame(2, false, &[0xA5]), |g, _, row| {
        rows.push((groups[g].channels.clone(), row.to_vec()))
    });
    let (channels, row) = &rows[0];
    assert_eq!(channels[0].name, "Two.A");
    assert_eq!(row[0], 5.0);
    assert!(row[1].is_nan());
    // Message1 has nothing that fits one byte: counted as too short.
    dec.decode(&frame(1, false, &[0xFF]), |_, _, _| panic!("no row"));
    let st = dec.stats();
    assert_eq!(st.broken_signals.get("Two.B"), Some(&1));
    assert_eq!(st.broken_signals.get("Message1.Signal1"), Some(&1));
    assert_eq!(st.too_short, 1);
}

#[test]
fn j1939_matches_the_pgn_and_records_the_source_address() {
    let bytes = std::fs::read(format!("{CORPUS}/cantools/dbc/j1939.dbc")).unwrap();
    let dbc = Dbc::parse(&bytes, "j1939.dbc").unwrap();
    let mut dec = CanDecoder::with_dbc("can", &[], Some(&dbc), &all()).unwrap();
    let groups = dec.groups();
    // Message1 is 0x15340201 (PDU1 PF 0x34: PGN 0x13400); another priority,
    // destination and source address still match it.
    let mut got = BTreeMap::new();
    dec.decode(&frame(0x0D34_FF7E, true, &[0xFE; 8]), |g, _, row| {
        for (c, v) in row.iter().enumerate() {
            got.insert(groups[g].channels[c].name.clone(), *v);
        }
    });
    assert_eq!(got.get("Message1.Signal1"), Some(&-2.0));
    assert_eq!(got.get("Message1.source_address"), Some(&126.0));
    assert_eq!(
        groups
            .iter()
            .find(|g| g.name == "can/Message1")
            .unwrap()
            .channels
            .len(),
        2
    );
}

#[test]
fn value_tables_become_channel_labels() {
    let bytes = std::fs::read(format!("{CORPUS}/cantools/dbc/choices.dbc")).unwrap();
    let dbc = Dbc::parse(&bytes, "choices.dbc").unwrap();
    let dec = CanDecoder::with_dbc("can", &[], Some(&dbc), &all()).unwrap();
    let labelled: Vec<_> = dec
        .groups()
        .into_iter()
        .flat_map(|g| g.channels)
        .filter_map(|c| Some((c.name, c.labels?)))
        .collect();
    assert!(!labelled.is_empty());
    let (name, labels) = &labelled[0];
    let sig = dbc.messages[0]
        .signals
        .iter()
        .find(|s| format!("{}.{}", dbc.messages[0].name, s.name) == *name)
        .unwrap();
    assert_eq!(labels.len(), sig.choices.len());
    let (raw, label) = &sig.choices[0];
    let key = (*raw as f64 * sig.factor + sig.offset).to_string();
    assert_eq!(labels.get(&key), Some(label));
}

/// Seeded mutations of corpus DBCs: parsing gives a DBC or an error naming
/// the file; a DBC that parses builds a decoder (or a decoder error) and
/// decodes frames of every length without panicking.
#[test]
fn fuzzed_dbcs_never_panic_in_the_parser_or_the_decoder() {
    let bases = [
        "cantools/dbc/multiplex_2.dbc",
        "cantools/dbc/issue_184_extended_mux_cascaded.dbc",
        "cantools/dbc/issue_184_extended_mux_independent_multiplexors.dbc",
        "cantools/dbc/j1939.dbc",
        "cantools/dbc/floating_point.dbc",
        "cantools/dbc/fd_test.dbc",
        "cantools/dbc/vframeformat_int.dbc",
    ];
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut parsed, mut refused, mut decoders) = (0, 0, 0);
    for case in 0..400 {
        let mut b = std::fs::read(format!("{CORPUS}/{}", bases[case % bases.len()])).unwrap();
        for _ in 0..1 + next() % 6 {
            let i = (next() % b.len() as u64) as usize;
            match next() % 3 {
                0 => b[i] ^= 1 << (next() % 8),
                1 => b[i] = b"0123456789Mm-:;\"| "[(next() % 18) as usize],
                _ => {
                    b.remove(i);
                }
            }
        }
        if next() % 4 == 0 {
            b.truncate((next() % b.len() as u64) as usize);
        }
        let dbc = match Dbc::parse(&b, "fuzz.dbc") {
            Ok(dbc) => dbc,
            Err(e) => {
                assert!(e.to_string().starts_with("fuzz.dbc:"), "{e}");
                refused += 1;
                continue;
            }
        };
        parsed += 1;
        let Ok(mut dec) = CanDecoder::with_dbc("can", &[], Some(&dbc), &all()) else {
            continue;
        };
        decoders += 1;
        for m in &dbc.messages {
            for len in [0usize, 1, 8, 64] {
                let data: Vec<u8> = (0..len).map(|_| next() as u8).collect();
                dec.decode(&frame(m.id, m.extended, &data), |_, _, _| {});
            }
        }
    }
    eprintln!("{parsed} parsed ({decoders} decoders), {refused} refused");
    assert!(
        parsed > 50 && refused > 50,
        "{parsed} parsed, {refused} refused"
    );
}
