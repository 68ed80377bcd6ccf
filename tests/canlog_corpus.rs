//! CAN log readers against python-can, on files nobody on this project
//! wrote: python-can's own ASC, BLF and TRC test files
//! (tests/data/corpus/python-can/) and frames of a vehicle bus written by
//! python-can's writers (tests/data/corpus/vehicle/). The expected frames
//! in tests/data/corpus/expected/canlog/ were made by python-can's readers
//! (make_canlog_expected.py beside them). Frame for frame: flags, id, DLC,
//! channel and data exact, times within 1 us; where the expectation notes
//! a relative-time format, one constant offset is allowed.

use rigscope::acquire::can::logs::{CanLogFormat, CanLogReader, LogFrame};
use rigscope::acquire::detect;
use rigscope::rig::FileFormat;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/corpus")
}

fn format_of(path: &Path) -> (CanLogFormat, FileFormat) {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "asc" => (CanLogFormat::Asc, FileFormat::Asc),
        "blf" => (CanLogFormat::Blf, FileFormat::Blf),
        "trc" => (CanLogFormat::Trc, FileFormat::Trc),
        "csv" => (CanLogFormat::PythonCanCsv, FileFormat::PythonCanCsv),
        "log" => (CanLogFormat::Candump, FileFormat::Candump),
        other => panic!("{}: no reader for .{other}", path.display()),
    }
}

fn read_all(path: &Path, format: CanLogFormat) -> (Vec<LogFrame>, u64) {
    let file = std::fs::File::open(path).unwrap();
    let mut r = CanLogReader::new(format, std::io::BufReader::new(file));
    let mut frames = Vec::new();
    while let Some(f) = r.next_frame().unwrap() {
        frames.push(f);
    }
    (frames, r.report().rejected)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Compares one file; returns the number of frames compared.
fn check(expected: &Path) -> usize {
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(expected).unwrap()).unwrap();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(doc["file"].as_str().unwrap());
    let (format, file_format) = format_of(&file);
    let head: Vec<u8> = std::fs::read(&file)
        .unwrap()
        .into_iter()
        .take(detect::HEAD_BYTES)
        .collect();
    let detected = detect::detect(&head).map(|d| d.format);
    assert_eq!(
        detected,
        Ok(file_format),
        "{}: recognised from the content",
        file.display()
    );
    let (ours, rejected) = read_all(&file, format);
    // python-can passes on a standard id above 0x7FF (test_CanFdMessage.blf
    // has two, 0x4444444 without the extended flag): no bus carries such a
    // frame and rigscope never truncates an id, so it rejects and counts
    // them. Every other frame must agree.
    let all = doc["frames"].as_array().unwrap();
    let impossible = |w: &&Value| {
        !w["extended"].as_bool().unwrap()
            && !w["error"].as_bool().unwrap()
            && w["id"].as_u64().unwrap() > 0x7FF
    };
    let want: Vec<&Value> = all.iter().filter(|w| !impossible(w)).collect();
    let expected_rejected = (all.len() - want.len()) as u64;
    assert_eq!(
        rejected,
        expected_rejected,
        "{}: rejected lines or objects",
        file.display()
    );
    assert_eq!(ours.len(), want.len(), "{}: frame count", file.display());
    // A relative-time file: python-can sums its steps in floats near
    // 1.7e9 s, which drifts by more than 1 us over hundreds of frames, so
    // there each step is compared (within 1 us) and the first time is
    // free: one constant offset.
    let relative = doc["note"]
        .as_str()
        .unwrap_or("")
        .contains("constant offset");
    let mut previous: Option<(i64, i64)> = None;
    for (k, (o, w)) in ours.iter().zip(want.iter().copied()).enumerate() {
        let at = format!("{} frame {k}", file.display());
        let f = &o.frame;
        let flags = (f.extended, f.remote, f.error, f.fd, f.brs, f.esi);
        let b = |key: &str| w[key].as_bool().unwrap();
        let want_flags = (
            b("extended"),
            b("remote"),
            b("error"),
            b("fd"),
            b("brs"),
            b("esi"),
        );
        assert_eq!(
            flags, want_flags,
            "{at}: extended, remote, error, fd, brs, esi"
        );
        assert_eq!(u64::from(f.id), w["id"].as_u64().unwrap(), "{at}: id");
        assert_eq!(u64::from(o.dlc), w["dlc"].as_u64().unwrap(), "{at}: dlc");
        let channel = w["channel"].as_i64();
        assert_eq!(o.channel.map(i64::from), channel, "{at}: channel");
        if !f.remote {
            assert_eq!(hex(f.payload()), w["data"].as_str().unwrap(), "{at}: data");
        }
        let want_ns = (w["timestamp"].as_f64().unwrap() * 1e9).round() as i64;
        if relative {
            if let Some((ours_before, want_before)) = previous {
                let step = (want_ns - want_before) - (f.t_ns - ours_before);
                assert!(step.abs() <= 1000, "{at}: time step differs by {step} ns");
            }
            previous = Some((f.t_ns, want_ns));
        } else {
            let diff = want_ns - f.t_ns;
            assert!(
                diff.abs() <= 1000,
                "{at}: time {} vs python-can {want_ns}",
                f.t_ns
            );
        }
    }
    ours.len()
}

fn expected_files(prefix: &str) -> Vec<PathBuf> {
    let dir = root().join("expected/canlog");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_str().unwrap();
            name.ends_with(".json") && name.starts_with(prefix)
        })
        .collect();
    files.sort();
    files
}

#[test]
fn python_can_test_files_read_as_python_can_reads_them() {
    let files: Vec<PathBuf> = expected_files("")
        .into_iter()
        .filter(|p| {
            !p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with("vehicle")
        })
        .collect();
    // 12 ASC, 6 BLF, 6 TRC files.
    assert_eq!(files.len(), 24, "{files:?}");
    let frames: usize = files.iter().map(|p| check(p)).sum();
    assert!(frames > 150, "{frames}");
}

#[test]
fn vehicle_frames_written_by_python_can_read_back_the_same() {
    let files = expected_files("vehicle");
    assert_eq!(files.len(), 6, "{files:?}");
    for f in &files {
        assert!(check(f) >= 400, "{}", f.display());
    }
}

#[test]
fn the_same_bus_reads_the_same_in_every_format() {
    // Frames of vehicle.log (candump) and vehicle.blf against each other:
    // ids and data equal, times within 1 us.
    let v = root().join("vehicle");
    let (log, _) = read_all(&v.join("vehicle.log"), CanLogFormat::Candump);
    for (name, format) in [
        ("vehicle.blf", CanLogFormat::Blf),
        ("vehicle.csv", CanLogFormat::PythonCanCsv),
        ("vehicle.asc", CanLogFormat::Asc),
    ] {
        let (other, _) = read_all(&v.join(name), format);
        assert_eq!(other.len(), log.len(), "{name}");
        let t0 = other[0].frame.t_ns - log[0].frame.t_ns;
        for (a, b) in log.iter().zip(&other) {
            assert_eq!(
                (a.frame.id, a.frame.extended),
                (b.frame.id, b.frame.extended),
                "{name}"
            );
            if !a.frame.remote {
                assert_eq!(a.frame.payload(), b.frame.payload(), "{name}");
            }
            let d = b.frame.t_ns - a.frame.t_ns - t0;
            assert!(d.abs() <= 1000, "{name}: {d} ns");
        }
    }
}
