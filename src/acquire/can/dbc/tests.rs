//! Tests of the DBC reader on small texts and on the public corpus files
//! (tests/data/corpus/cantools/dbc, opendbc), and a seeded fuzz.

use super::*;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/corpus");

fn corpus(path: &str) -> Vec<u8> {
    std::fs::read(format!("{CORPUS}/{path}")).unwrap()
}

fn parse_text(text: &str) -> Result<Dbc, DbcError> {
    Dbc::parse(text.as_bytes(), "t.dbc")
}

#[test]
fn a_message_with_everything() {
    let text = "VERSION \"\"\nNS_ :\n\tCM_\n\tBA_DEF_\nBS_:\nBU_: A B\n\
        BO_ 2566848766 Big: 8 A\n SG_ Mux M : 0|8@1+ (1,0) [0|0] \"\" B\n \
        SG_ T m1 : 15|16@0- (0.1,-40) [-40|100] \"\u{b0}C\" A,B\n\
        BO_ 1568 Small: 64 B\n SG_ F : 0|32@1- (1,0) [0|0] \"\" A\n\
        CM_ SG_ 2566848766 T \"a comment;\nspanning lines\";\n\
        BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\";\n\
        BA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN\";\n\
        BA_ \"VFrameFormat\" BO_ 2566848766 3;\n\
        VAL_ 2566848766 Mux 1 \"one\" 2 \"two\" ;\nVAL_TABLE_ Onoff 0 \"off\" 1 \"on\";\n\
        SIG_VALTYPE_ 1568 F : 1;\n";
    let dbc = parse_text(text).unwrap();
    assert_eq!(dbc.nodes, ["A", "B"]);
    let big = &dbc.messages[0];
    assert_eq!((big.id, big.extended, big.size), (0x18FF_00FE, true, 8));
    let t = big.signal("T").unwrap();
    assert_eq!((t.start_bit, t.length, t.signed), (15, 16, true));
    assert_eq!(t.byte_order, ByteOrder::BigEndian);
    assert_eq!(
        (t.factor, t.offset, t.min, t.max),
        (0.1, -40.0, Some(-40.0), Some(100.0))
    );
    assert_eq!(t.unit, "\u{b0}C");
    assert_eq!(t.receivers, ["A", "B"]);
    assert_eq!(t.multiplexer.as_deref(), Some("Mux"));
    assert_eq!(t.multiplexer_ids, [(1, 1)]);
    let mux = big.signal("Mux").unwrap();
    assert_eq!((mux.min, mux.max), (None, None));
    assert_eq!(
        mux.choices,
        [(1, "one".to_string()), (2, "two".to_string())]
    );
    assert_eq!(dbc.frame_format(big).as_deref(), Some("J1939PG"));
    assert!(dbc.is_j1939(big));
    let small = &dbc.messages[1];
    assert_eq!((small.id, small.extended, small.size), (0x620, false, 64));
    assert_eq!(small.signals[0].value_type, ValueType::Float32);
    assert!(!dbc.is_j1939(small));
    assert_eq!(dbc.value_tables[0].0, "Onoff");
}

#[test]
fn ids_never_truncate() {
    // 0x40140639 without the flag: can-dbc cut it to 0x639; cantools refuses it.
    let e = parse_text("BO_ 1075054137 M: 8 X\n").unwrap_err();
    assert_eq!((e.file(), e.line()), ("t.dbc", 1));
    let msg = e.to_string();
    assert!(
        msg.contains("t.dbc:1") && msg.contains("0x40140639"),
        "{msg}"
    );
    // Bit 31 with more than 29 bits; more than 32 bits.
    assert!(parse_text("\nBO_ 4294967295 M: 8 X\n").is_err_and(|e| e.line() == 2));
    assert!(parse_text("BO_ 4294967296 M: 8 X\n").is_err());
    let ok = parse_text("BO_ 2047 A: 8 X\nBO_ 2684354559 B: 8 X\n").unwrap();
    assert_eq!((ok.messages[0].id, ok.messages[0].extended), (0x7FF, false));
    assert_eq!(
        (ok.messages[1].id, ok.messages[1].extended),
        (0x1FFF_FFFF, true)
    );
}

#[test]
fn windows_1252_units_are_kept() {
    let dbc = Dbc::parse(&corpus("cantools/dbc/cp1252.dbc"), "cp1252.dbc").unwrap();
    assert_eq!(dbc.encoding, Some(Encoding::Windows1252));
    let mut text = b"BO_ 1 M: 8 X\n SG_ R : 0|16@1- (0.1,0) [0|0] \"".to_vec();
    text.extend_from_slice(b"\xB0/s\" X\n");
    let dbc = Dbc::parse(&text, "r.dbc").unwrap();
    assert_eq!(dbc.messages[0].signals[0].unit, "\u{b0}/s");
}

#[test]
fn extended_multiplexing_is_resolved_as_cantools() {
    let dbc = Dbc::parse(
        &corpus("cantools/dbc/issue_184_extended_mux_cascaded.dbc"),
        "c.dbc",
    )
    .unwrap();
    let m = &dbc.messages[0];
    let get = |n: &str| {
        let s = m.signal(n).unwrap();
        (s.multiplexer.clone(), s.multiplexer_ids.clone())
    };
    assert_eq!(get("MUX_A"), (None, vec![]));
    assert_eq!(get("muxed_A_2_MUX_B"), (Some("MUX_A".into()), vec![(2, 2)]));
    assert_eq!(
        get("muxed_B_0"),
        (Some("muxed_A_2_MUX_B".into()), vec![(0, 0)])
    );
    let dbc = Dbc::parse(
        &corpus("cantools/dbc/issue_184_extended_mux_multiple_values.dbc"),
        "v.dbc",
    )
    .unwrap();
    let s = dbc.messages[0].signal("muxed_0_3_4_5").unwrap();
    assert_eq!(s.multiplexer_ids, [(0, 0), (3, 5)]);
    // Two multiplexors without SG_MUL_VAL_: marked signals are always there.
    let dbc = parse_text(
        "BO_ 1 M: 8 X\n SG_ A M : 0|8@1+ (1,0) [0|0] \"\" X\n SG_ B M : 8|8@1+ (1,0) [0|0] \"\" X\n \
         SG_ C m1 : 16|8@1+ (1,0) [0|0] \"\" X\n",
    )
    .unwrap();
    assert_eq!(dbc.messages[0].signal("C").unwrap().multiplexer, None);
}

#[test]
fn errors_name_the_file_line_and_quote_it() {
    let cases = [
        ("BO_ 1 M: 8 X\n SG_ S : 0|8@2+ (1,0) [0|0] \"\" X\n", 2),
        ("BO_ 1 M: 8 X\n SG_ S x1 : 0|8@1+ (1,0) [0|0] \"\" X\n", 2),
        ("\n\nCM_ \"never closed;\n", 3),
        ("BO_ 1 M: 8 X\nCM_ BO_ 1 \"no semicolon\"", 2),
        ("\nWHAT 1 2 3;", 2),
        ("SG_ S : 0|8@1+ (1,0) [0|0] \"\" X\n", 1),
        ("BO_ 1275 2017_5: 8 XXX\n", 1),
        ("VAL_ 1 S 1.5 \"x\";", 1),
    ];
    for (text, line) in cases {
        let e = parse_text(text).unwrap_err();
        assert_eq!(e.line(), line, "{text:?}: {e}");
        let msg = e.to_string();
        assert!(msg.starts_with(&format!("t.dbc:{line}")), "{msg}");
        assert!(msg.chars().all(|c| !c.is_control()), "{msg}");
    }
}

#[test]
fn the_independent_sig_msg_is_left_out() {
    let dbc = parse_text(
        "BO_ 3221225472 VECTOR__INDEPENDENT_SIG_MSG: 0 Vector__XXX\n \
         SG_ S : 0|8@1+ (1,0) [0|0] \"\" X\n",
    )
    .unwrap();
    assert!(dbc.messages.is_empty());
}

/// A small deterministic generator (xorshift), so the fuzz is seeded.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    match rng.below(4) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(b.len());
                if let Some(x) = b.get_mut(i) {
                    *x ^= 1 << rng.below(8);
                }
            }
        }
        1 => b.truncate(rng.below(b.len())),
        2 => {
            let text = String::from_utf8_lossy(&b).into_owned();
            let mut lines: Vec<&str> = text.lines().collect();
            for _ in 0..1 + rng.below(4) {
                let (i, j) = (rng.below(lines.len()), rng.below(lines.len()));
                if i < lines.len() && j < lines.len() {
                    lines.swap(i, j);
                }
            }
            b = lines.join("\n").into_bytes();
        }
        _ => {
            const PIECES: [&[u8]; 8] = [
                b"\"",
                b";",
                b"m1M",
                b" M ",
                b"-",
                b"99999999999",
                b":",
                b"\n",
            ];
            let i = rng.below(b.len());
            let piece = PIECES[rng.below(PIECES.len())];
            b.splice(i.min(b.len())..i.min(b.len()), piece.iter().copied());
        }
    }
    b
}

#[test]
fn fuzzed_dbcs_parse_or_name_the_file() {
    let bases = [
        "cantools/dbc/multiplex_2.dbc",
        "cantools/dbc/issue_184_extended_mux_cascaded.dbc",
        "cantools/dbc/choices.dbc",
        "cantools/dbc/j1939.dbc",
        "cantools/dbc/cp1252.dbc",
        "cantools/dbc/motohawk.dbc",
    ];
    let mut rng = Rng(0x5EED_DBC0_1234_5678);
    let (mut ok, mut failed) = (0, 0);
    for case in 0..600 {
        let base = corpus(bases[case % bases.len()]);
        let text = mutate(&mut rng, &base);
        match Dbc::parse(&text, "fuzz.dbc") {
            Ok(_) => ok += 1,
            Err(e) => {
                failed += 1;
                let msg = e.to_string();
                assert!(msg.starts_with("fuzz.dbc:"), "case {case}: {msg}");
                assert!(msg.len() < 400, "case {case}: {msg}");
            }
        }
    }
    assert!(ok > 0 && failed > 0, "{ok} parsed, {failed} failed");
}
