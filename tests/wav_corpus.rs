//! The third-party WAV corpus (hound's and SciPy's test files) read by
//! rigscope and compared value for value with what soundfile (libsndfile)
//! reads, from `tests/data/corpus/expected/wav/*.json`
//! (`make_wav_expected.py`). Every channel is mapped with full_scale 1,
//! scale 1 and offset 0, so rigscope's values are the normalised samples
//! soundfile returns as float64. Files soundfile refuses are refused here
//! too, naming the format; the differences are listed in `DIFFERENT`.

use rigscope::acquire::wav::{WavDecoder, WavError};
use rigscope::rig::{Channel, ChannelMapping, Origin};
use serde_json::Value;
use std::io::Cursor;
use std::path::{Path, PathBuf};

const TOLERANCE: f64 = 1e-12;

/// Files soundfile refuses that rigscope reads, and why.
const DIFFERENT: &[(&str, &str)] = &[];

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/corpus")
}

fn channels(n: usize) -> Vec<Channel> {
    (0..n)
        .map(|w| Channel {
            name: format!("c{w}"),
            quantity: "signal".into(),
            unit: String::new(),
            scale: 1.0,
            offset: 0.0,
            harvester: 0,
            description: String::new(),
            source: None,
            noise_rms: 0.0,
            resolution: 0.0,
            mapping: ChannelMapping {
                wav_channel: Some(w),
                full_scale: Some(1.0),
                ..Default::default()
            },
            origin: Origin::Override {
                argument: "test".into(),
            },
        })
        .collect()
}

/// Every frame of `bytes`, per channel; the decoder for its report.
fn read_all(bytes: &[u8], name: &str) -> Result<(Vec<Vec<f64>>, f64, u64), WavError> {
    // Learn the channel count from a first open, then map them all.
    let probe = WavDecoder::open(Cursor::new(bytes), name, &channels(1), "wav")?;
    let n = usize::from(probe.format().channels);
    let mut d = WavDecoder::open(Cursor::new(bytes), name, &channels(n), "wav")?;
    let mut cols = vec![Vec::new(); n];
    while let Some(b) = d.next_block(0, 1000, 0, 0)? {
        for (c, col) in cols.iter_mut().enumerate() {
            col.extend(b.column(c, n));
        }
    }
    Ok((cols, d.rate_hz(), d.input().rejected))
}

/// Neumaier's compensated sum: close to Python's exactly rounded fsum.
fn sum(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for v in values {
        let t = s + v;
        c += if s.abs() >= v.abs() {
            (s - t) + v
        } else {
            (v - t) + s
        };
        s = t;
    }
    s + c
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: rigscope {got:e}, soundfile {want:e}"
    );
}

fn check_values(file: &str, e: &Value, cols: &[Vec<f64>], rate: f64) {
    let frames = e["frames"].as_u64().unwrap() as usize;
    assert_eq!(
        cols.len(),
        e["channels"].as_u64().unwrap() as usize,
        "{file}"
    );
    assert_eq!(rate, e["rate_hz"].as_f64().unwrap(), "{file}");
    for (c, col) in cols.iter().enumerate() {
        assert_eq!(col.len(), frames, "{file}: frames of channel {c}");
        let first = floats(&e["first"][c]);
        let last = floats(&e["last"][c]);
        for (k, want) in first.iter().enumerate() {
            close(
                &format!("{file} ch {c} frame {k}"),
                col[k],
                *want,
                TOLERANCE,
            );
        }
        let base = frames - last.len();
        for (k, want) in last.iter().enumerate() {
            let at = format!("{file} ch {c} frame {}", base + k);
            close(&at, col[base + k], *want, TOLERANCE);
        }
        let tol = TOLERANCE * (frames.max(1) as f64);
        let s = e["sum"][c].as_f64().unwrap();
        close(
            &format!("{file} ch {c} sum"),
            sum(col.iter().copied()),
            s,
            tol,
        );
        let q = e["sum_squares"][c].as_f64().unwrap();
        let got = sum(col.iter().map(|v| v * v));
        close(&format!("{file} ch {c} sum of squares"), got, q, tol);
    }
}

#[test]
fn every_corpus_wav_agrees_with_soundfile() {
    let dir = corpus().join("expected/wav");
    let mut jsons: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    jsons.sort();
    assert!(jsons.len() >= 40, "expected files: {}", jsons.len());
    let (mut agreed, mut refused) = (0, 0);
    for json in &jsons {
        let e: Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        let file = e["file"].as_str().unwrap();
        let bytes = std::fs::read(corpus().join(file)).unwrap();
        let result = read_all(&bytes, file);
        match (&e["refused"], result) {
            (Value::Null, Ok((cols, rate, _))) => {
                check_values(file, &e, &cols, rate);
                agreed += 1;
            }
            (Value::Null, Err(err)) => panic!("{file}: soundfile reads it, rigscope: {err}"),
            (Value::String(why), Ok(_)) => {
                let known = DIFFERENT.iter().any(|(f, _)| *f == file);
                assert!(
                    known,
                    "{file}: soundfile refuses it ({why}), rigscope reads it"
                );
            }
            (Value::String(_), Err(err)) => {
                let text = err.to_string();
                assert!(text.starts_with(&format!("{file}: ")), "{text}");
                refused += 1;
            }
            (other, _) => panic!("{file}: bad expectation {other}"),
        }
    }
    eprintln!("{agreed} files agree value for value, {refused} refused by both");
    assert!(
        agreed >= 30 && refused >= 8,
        "{agreed} agreed, {refused} refused"
    );
}

fn refusal(file: &str) -> String {
    let bytes = std::fs::read(corpus().join(file)).unwrap();
    match read_all(&bytes, file) {
        Ok(_) => panic!("{file} was read"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn refusals_name_the_file_and_the_format() {
    let cases = [
        (
            "scipy/test-8000Hz-le-3ch-5S-36bit.wav",
            "36-bit integer PCM",
        ),
        (
            "scipy/test-8000Hz-le-3ch-5S-64bit.wav",
            "64-bit integer PCM",
        ),
        (
            "scipy/test-44100Hz-le-1ch-4bytes-early-eof-no-data.wav",
            "no data chunk: the file ends at byte 72",
        ),
        (
            "scipy/test-44100Hz-le-1ch-4bytes-incomplete-chunk.wav",
            "no data chunk: the file ends at byte 13",
        ),
        (
            "hound/fuzz/crash-e5471f5b58397287b509db7d026e95f1724454f5.wav",
            "0 bits per sample",
        ),
    ];
    for (file, says) in cases {
        let e = refusal(file);
        assert!(e.starts_with(&format!("{file}: ")), "{e}");
        assert!(e.contains(says), "{file}: {e}");
    }
}

#[test]
fn a_file_cut_short_keeps_its_frames_and_says_where_it_ends() {
    let file = "scipy/test-44100Hz-le-1ch-4bytes-early-eof.wav";
    let bytes = std::fs::read(corpus().join(file)).unwrap();
    let mut d = WavDecoder::open(Cursor::new(&bytes[..]), file, &channels(1), "wav").unwrap();
    let mut rows = 0;
    while let Some(b) = d.next_block(0, 100, 0, 0).unwrap() {
        rows += b.rows();
    }
    assert_eq!(rows, 236);
    let r = d.input();
    assert_eq!((r.format.as_str(), r.read, r.rejected), ("wav", 237, 1));
    let first = r.first_rejected.as_ref().unwrap();
    assert_eq!(first.location, "byte 1024");
    assert!(first.reason.contains("17640 declared"), "{}", first.reason);
    let events = d.take_events();
    let cut: Vec<_> = events
        .iter()
        .filter(|e| e.kind == rigscope::recording::EventKind::ParseError)
        .collect();
    assert_eq!(cut.len(), 1, "{events:?}");
    assert!(cut[0].message.starts_with(file), "{}", cut[0].message);
    assert!(cut[0].message.contains("byte 1024"), "{}", cut[0].message);
}

#[test]
fn twenty_four_bits_in_thirty_two_are_left_justified() {
    // hound wrote this file with the 24 bits in the low bytes; the spec
    // and libsndfile read the 32-bit container: 0x00FFFFA0 / 2^31.
    let file = "hound/waveformatextensible-24bit-4byte-48kHz-stereo.wav";
    let bytes = std::fs::read(corpus().join(file)).unwrap();
    let (cols, _, _) = read_all(&bytes, file).unwrap();
    assert_eq!(cols[0][0], f64::from(0x00FF_FFA0) / 2147483648.0);
}
