//! Unit tests of the line decoder (kept beside it to keep `lines.rs` short).

use super::*;
use crate::rig::ChannelMapping;

pub(crate) fn channel(name: &str, field: FieldRef, scale: f64, offset: f64) -> Channel {
    Channel {
        name: name.to_string(),
        quantity: "voltage".into(),
        unit: "V".into(),
        scale,
        offset,
        harvester: 0,
        description: String::new(),
        source: None,
        noise_rms: 0.0,
        resolution: 0.0,
        mapping: ChannelMapping {
            field: Some(field),
            ..ChannelMapping::default()
        },
        origin: Origin::File {
            origin: "rigs/test.toml".into(),
            line: 7,
            column: 1,
        },
    }
}

fn config(header: HeaderMode, time_field: Option<FieldRef>) -> DecoderConfig {
    DecoderConfig {
        stream: "/dev/ttyTEST".into(),
        origin: Origin::Override {
            argument: "test".into(),
        },
        delimiter: Delimiter::Auto,
        header,
        time_field,
        time_unit: TimeUnit::S,
        resync_at_start: false,
    }
}

fn three_channels() -> Vec<Channel> {
    vec![
        channel("a", FieldRef::Index(1), 1.0, 0.0),
        channel("b", FieldRef::Index(2), 2.0, 1.0),
        channel("c", FieldRef::Index(4), 1.0, 0.0),
    ]
}

fn decode(d: &mut LineDecoder, bytes: &[u8]) -> RowBuffer {
    let mut rows = RowBuffer::default();
    d.feed(bytes, 42, &mut rows).unwrap();
    rows
}

const TEXT: &[u8] = b"0.001,1.5,2,x,3\n0.002,2.5,3,y,4\r\n0.003,3.5,4,z,5\n";

#[test]
fn decodes_scaled_rows_with_device_time() {
    let mut d = LineDecoder::new(
        config(HeaderMode::Absent, Some(FieldRef::Index(0))),
        &three_channels(),
    )
    .unwrap();
    let rows = decode(&mut d, TEXT);
    assert_eq!(
        rows.values,
        vec![1.5, 5.0, 3.0, 2.5, 7.0, 4.0, 3.5, 9.0, 5.0]
    );
    assert_eq!(
        rows.t_device_ns,
        vec![Some(1_000_000), Some(2_000_000), Some(3_000_000)]
    );
    assert_eq!(rows.t_host_ns, vec![42; 3]);
    assert_eq!(d.stats().lines_ok, 3);
    assert_eq!(d.stats().error_lines(), 0);
}

#[test]
fn any_chunking_gives_the_same_rows() {
    let whole = {
        let mut d = LineDecoder::new(config(HeaderMode::Absent, None), &three_channels()).unwrap();
        decode(&mut d, TEXT)
    };
    for size in 1..TEXT.len() {
        let mut d = LineDecoder::new(config(HeaderMode::Absent, None), &three_channels()).unwrap();
        let mut rows = RowBuffer::default();
        for chunk in TEXT.chunks(size) {
            d.feed(chunk, 42, &mut rows).unwrap();
        }
        assert_eq!(rows, whole, "chunk size {size}");
    }
}

#[test]
fn header_names_resolve_and_repeats_are_skipped() {
    let channels = vec![
        channel("z", FieldRef::Name("accel_z".into()), 1.0, 0.0),
        channel("v", FieldRef::Index(1), 1.0, 0.0),
    ];
    let mut cfg = config(HeaderMode::Present, Some(FieldRef::Name("t_ms".into())));
    cfg.time_unit = TimeUnit::Ms;
    let mut d = LineDecoder::new(cfg, &channels).unwrap();
    let rows = decode(
        &mut d,
        b"t_ms\tv\taccel_z\n1.5\t0.1\t-9.81\nt_ms\tv\taccel_z\n2\t0.2\t-9.80\n",
    );
    assert_eq!(rows.values, vec![-9.81, 0.1, -9.80, 0.2]);
    assert_eq!(rows.t_device_ns, vec![Some(1_500_000), Some(2_000_000)]);
    assert_eq!(d.stats().header_lines, 2);
}

#[test]
fn auto_header_and_whitespace_delimiter() {
    let channels = vec![channel("v", FieldRef::Name("volts".into()), 1.0, 0.0)];
    let mut d = LineDecoder::new(
        DecoderConfig::csv_file(
            "log.txt",
            Origin::Override {
                argument: "test".into(),
            },
            Delimiter::Auto,
            FieldRef::Index(0),
            TimeUnit::S,
        ),
        &channels,
    )
    .unwrap();
    let rows = decode(&mut d, b"  time   volts \n 0.5  3.25\n1.0 3.5\n");
    assert_eq!(rows.values, vec![3.25, 3.5]);
    assert_eq!(
        rows.t_device_ns,
        vec![Some(500_000_000), Some(1_000_000_000)]
    );
}

#[test]
fn name_without_header_is_a_start_up_error_naming_the_channel() {
    let channels = vec![channel("z", FieldRef::Name("accel_z".into()), 1.0, 0.0)];
    let e = LineDecoder::new(config(HeaderMode::Absent, None), &channels).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("`z`") && text.contains("rigs/test.toml:7:1"),
        "{text}"
    );
}

#[test]
fn field_past_the_line_is_a_start_up_error_at_the_first_line() {
    let mut d = LineDecoder::new(config(HeaderMode::Absent, None), &three_channels()).unwrap();
    let mut rows = RowBuffer::default();
    let e = d.feed(b"\n1,2,3\n", 0, &mut rows).unwrap_err();
    assert_eq!(
        *e.kind(),
        LineErrorKind::FieldOutOfRange {
            channel: "c".into(),
            origin: three_channels()[2].origin.clone(),
            index: 4,
            fields: 3,
            stream: "/dev/ttyTEST".into(),
            line: 2,
        }
    );
    assert!(e.to_string().contains("line 2 of /dev/ttyTEST"));
}

#[test]
fn unknown_header_name_lists_the_header() {
    let channels = vec![channel("z", FieldRef::Name("accel_z".into()), 1.0, 0.0)];
    let mut d = LineDecoder::new(config(HeaderMode::Present, None), &channels).unwrap();
    let e = d
        .feed(b"t,accel_x\n", 0, &mut RowBuffer::default())
        .unwrap_err();
    assert!(e.to_string().contains("it has: t, accel_x"), "{e}");
}

#[test]
fn bad_lines_are_counted_and_skipped() {
    let mut d = LineDecoder::new(
        config(HeaderMode::Absent, Some(FieldRef::Index(0))),
        &three_channels(),
    )
    .unwrap();
    let mut text = b"0.001,1.5,2,x,3\n".to_vec();
    text.extend_from_slice(b"0.002,1.5,2\n"); // too few fields
    text.extend_from_slice(b"\xff\xfe,1,2,3,4\n"); // not UTF-8
    text.extend_from_slice(&vec![b'7'; 5000]); // too long, split over feeds
    text.push(b'\n');
    text.extend_from_slice(b"0.004,1.5,oops,x,3\n"); // channel b
    text.extend_from_slice(b"0.005,nan?,2,x,3e\n"); // channels a and c
    text.extend_from_slice(b"12:00,1.5,2,x,3\n"); // time
    text.extend_from_slice(b"\n\r\n"); // empty
    text.extend_from_slice(b"0.009,9,9,x,9\n");
    let mut rows = RowBuffer::default();
    for chunk in text.chunks(1000) {
        d.feed(chunk, 0, &mut rows).unwrap();
    }
    let s = d.stats();
    assert_eq!(rows.values, vec![1.5, 5.0, 3.0, 9.0, 19.0, 9.0]);
    assert_eq!(
        (s.lines_ok, s.bad_field_count, s.bad_utf8, s.too_long),
        (2, 1, 1, 1)
    );
    assert_eq!((s.bad_time, s.lines_with_value_errors), (1, 2));
    assert_eq!(s.value_errors, vec![1, 1, 1]);
    assert_eq!(s.empty_lines, 2);
    assert_eq!(s.bytes, text.len() as u64);
    // Every rejected line is kept with its number, excerpt and reason.
    let r = d.input_report();
    assert_eq!((r.read, r.rejected), (8, 6));
    let taken = d.take_rejected();
    let got: Vec<(&str, &str)> = taken
        .iter()
        .map(|i| (i.location.as_str(), i.reason.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            ("line 2", "3 fields where the first line has 5"),
            ("line 3", "not UTF-8"),
            ("line 4", "longer than 4096 bytes"),
            ("line 5", "not a number for channel(s) b"),
            ("line 6", "not a number for channel(s) a, c"),
            ("line 7", "the time (field 0) is not a number"),
        ]
    );
    assert_eq!(taken[1].excerpt, "\\xFF\\xFE,1,2,3,4");
    assert_eq!(taken[2].excerpt, format!("{}...", "7".repeat(60)));
    assert_eq!(taken[6 - 1].excerpt, "12:00,1.5,2,x,3");
    assert_eq!(r.first_rejected.as_ref(), Some(&taken[0]));
    assert!(d.take_rejected().is_empty());
}

#[test]
fn a_byte_order_mark_before_the_header_is_skipped() {
    let chans = [channel("v", FieldRef::Name("v".into()), 1.0, 0.0)];
    let mut d = LineDecoder::new(
        config(HeaderMode::Auto, Some(FieldRef::Name("t".into()))),
        &chans,
    )
    .unwrap();
    let rows = decode(&mut d, b"\xEF\xBB\xBFt,v\r\n0.5,2\r\n\xEF\xBB\xBFt,v\r\n");
    assert_eq!(rows.values, vec![2.0]);
    assert_eq!(rows.t_device_ns, vec![Some(500_000_000)]);
    // Only the first line's mark is one; later it is a bad line.
    assert_eq!(d.stats().header_lines, 1);
    assert_eq!(d.input_report().rejected, 1);
}

#[test]
fn resync_discards_the_first_partial_line() {
    let mut cfg = config(HeaderMode::Absent, None);
    cfg.resync_at_start = true;
    let mut d = LineDecoder::new(cfg, &three_channels()).unwrap();
    // Opened mid-line: "5,6" would have fixed a 2-field layout.
    let rows = decode(&mut d, b"5,6\n0,1,2,3,4\n");
    assert_eq!(rows.values, vec![1.0, 5.0, 4.0]);
    assert_eq!(d.stats().resync_bytes, 4);
    d.feed(b"0,1,2,3", 0, &mut RowBuffer::default()).unwrap();
    d.discard_partial(true);
    let rows = decode(&mut d, b",4\n0,2,2,3,4\n");
    assert_eq!(rows.values, vec![2.0, 5.0, 4.0]);
    assert_eq!(d.stats().partial_discarded, 1);
}

#[test]
fn reader_decodes_a_file_without_a_final_line_end() {
    let channels = vec![channel("v", FieldRef::Index(1), 1.0, 0.0)];
    let mut d = LineDecoder::new(
        DecoderConfig::csv_file(
            "f.csv",
            Origin::Override {
                argument: "test".into(),
            },
            Delimiter::Comma,
            FieldRef::Index(0),
            TimeUnit::Us,
        ),
        &channels,
    )
    .unwrap();
    let mut rows = RowBuffer::default();
    let file = std::io::Cursor::new(b"t_us,v\n10,1\n20,2".to_vec());
    d.decode_reader(std::io::BufReader::new(file), 0, &mut rows)
        .unwrap();
    assert_eq!(rows.values, vec![1.0, 2.0]);
    assert_eq!(rows.t_device_ns, vec![Some(10_000), Some(20_000)]);
    assert_eq!(d.stats().bytes, 16);
}

#[test]
fn time_is_parsed_exactly_from_the_digits() {
    use TimeUnit::*;
    let cases: &[(&str, TimeUnit, Option<i64>)] = &[
        ("12.345678", S, Some(12_345_678_000)),
        ("1700000000.123456789", S, Some(1_700_000_000_123_456_789)),
        ("0.1", S, Some(100_000_000)),
        ("1.5e-3", S, Some(1_500_000)),
        ("2E3", Ms, Some(2_000_000_000)),
        ("-0.0000000015", S, Some(-2)),
        ("0.0000000014", S, Some(1)),
        ("+7", Us, Some(7_000)),
        ("123", Ns, Some(123)),
        (".5", S, Some(500_000_000)),
        ("", S, None),
        ("-", S, None),
        ("1e", S, None),
        ("1.2.3", S, None),
        ("12:00", S, None),
        ("99999999999", S, None),
    ];
    for &(text, unit, want) in cases {
        assert_eq!(parse_time_ns(text, unit), want, "{text} {unit:?}");
    }
}

/// The byte splitter and the quick trim of the hot path give what
/// `str::split` and `str::trim` give, on the awkward cases: empty fields,
/// a trailing separator, non-ASCII text, Unicode and ASCII whitespace.
#[test]
fn fast_split_and_trim_match_the_str_methods() {
    let lines = [
        "",
        ",",
        "a,,b,",
        "1.5, -2 ,\u{a0}3\u{a0},\t4\u{b},x",
        "é,ü€,\u{2003}7",
        " 8 ",
        "9",
    ];
    for sep in [b',', b'\t'] {
        for line in lines {
            let mut fast = Vec::new();
            let n = for_each_field(line, Separator::Byte(sep), |_, f| fast.push(f.to_string()));
            let slow: Vec<&str> = line.split(char::from(sep)).collect();
            assert_eq!(fast, slow, "{line:?}");
            assert_eq!(n, slow.len());
            for f in slow {
                assert_eq!(trim(f), f.trim(), "{f:?}");
            }
        }
    }
}
