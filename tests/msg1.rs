//! Messages that sent users the wrong way (issue 12), at the process
//! boundary: a file still being written is not "18446744073709551615 bytes"
//! and `recover` does not advise running `recover`; `info` on a CSV says
//! what the file is and that `convert` reads it; `replay` and `record` say
//! what they wrote or played, where, how many rows and how long; `info`
//! names the clock of `first_s` and gives a UTC start.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test; `RIGSCOPE_BIN` points these tests at another
/// build (e.g. the code before this change, to see them fail there).
fn exe() -> String {
    std::env::var("RIGSCOPE_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_rigscope").to_string())
}

fn rigscope(args: &[&str]) -> Output {
    Command::new(exe())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("run rigscope")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-msg1-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The shipped recording as a writer leaves it mid-chunk: cut inside its
/// tenth chunk, whose length field still holds the placeholder (all ones)
/// the MCAP writer fills in when the chunk closes.
fn still_being_written(dir: &Path) -> PathBuf {
    let mut bytes = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/shaker-table-3-1.mcap"),
    )
    .unwrap();
    let (mut pos, mut chunks) = (8usize, 0);
    loop {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == 0x06 {
            chunks += 1;
            if chunks == 10 {
                bytes.truncate(pos + 9 + len / 2);
                bytes[pos + 1..pos + 9].copy_from_slice(&u64::MAX.to_le_bytes());
                break;
            }
        }
        pos += 9 + len;
    }
    let path = dir.join("live.mcap");
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn recover_on_a_file_being_written_names_the_unwritten_length() {
    let dir = scratch("recover");
    let live = still_being_written(&dir);
    let fixed = dir.join("fixed.mcap");
    let o = rigscope(&["recover", s(&live), "--out", s(&fixed)]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("impossible length field"), "{out}");
    assert!(out.contains("never written"), "{out}");
    assert!(!out.contains("18446744073709551615"), "{out}");
    assert!(!out.contains("rigscope recover"), "{out}");

    // `info` says the same of the length, and may send the user to recover.
    let o = rigscope(&["info", s(&live)]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("never written"), "{out}");
    assert!(!out.contains("18446744073709551615"), "{out}");
}

#[test]
fn info_on_a_csv_says_what_it_is_and_sends_to_convert() {
    let o = rigscope(&["info", "recordings/daq.csv"]);
    let out = text(&o);
    assert!(!o.status.success(), "{out}");
    assert!(
        out.contains("recordings/daq.csv is a csv file, not an MCAP recording"),
        "{out}"
    );
    assert!(
        out.contains("`rigscope convert recordings/daq.csv --rig RIG --out OUT.mcap`"),
        "{out}"
    );
    assert!(!out.contains("recover"), "{out}");

    // Not a format rigscope reads at all: still no `recover`.
    let dir = scratch("info-other");
    let other = dir.join("notes.bin");
    std::fs::write(&other, [0u8, 1, 2, 3, 0xff, 0xfe, 7, 9, 0, 0]).unwrap();
    let o = rigscope(&["info", s(&other)]);
    let out = text(&o);
    assert!(!o.status.success(), "{out}");
    assert!(out.contains("is not an MCAP recording"), "{out}");
    assert!(out.contains("rigscope convert"), "{out}");
    assert!(!out.contains("recover"), "{out}");
}

#[test]
fn replay_says_what_it_played_and_wrote_where() {
    let dir = scratch("replay");
    let out_file = dir.join("slice.mcap");
    let o = rigscope(&[
        "replay",
        "recordings/shaker-table-3-1.mcap",
        "--max-speed",
        "--from-s",
        "1",
        "--to-s",
        "3",
        "--out",
        s(&out_file),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("wrote played"), "{err}");
    let played = err
        .lines()
        .find(|l| l.starts_with("played recordings/shaker-table-3-1.mcap: "))
        .unwrap_or_else(|| panic!("no played line:\n{err}"));
    // Seconds 1 to 3 at 1 kHz: 2000 rows, 1.999 s from first to last.
    assert!(played.contains(": 2000 rows (1.999 s of data)"), "{played}");
    let wrote = format!("wrote recording {}: ", out_file.display());
    let line = err
        .lines()
        .find(|l| l.starts_with(&wrote))
        .unwrap_or_else(|| panic!("no {wrote:?} line:\n{err}"));
    assert!(
        line.contains(" s of data)") && line.contains(" bytes"),
        "{line}"
    );
}

#[test]
fn demo_does_not_say_wrote_summary() {
    let dir = scratch("demo");
    let o = rigscope(&[
        "demo",
        "--duration-s",
        "2",
        "--viewer",
        "none",
        "--out-dir",
        s(&dir),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(!err.lines().any(|l| l == "wrote summary"), "{err}");
    assert!(err.contains("wrote recording "), "{err}");
}

#[test]
fn info_names_the_clock_of_first_s_and_the_utc_start() {
    let o = rigscope(&["info", "recordings/shaker-table-3-1.mcap", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let g = &json["groups"][0];
    let clock = g["clock"].as_str().expect("clock");
    assert!(clock == "unix" || clock == "source", "{g}");
    assert_eq!(g["start_utc"].is_string(), clock == "unix", "{g}");

    let o = rigscope(&["info", "recordings/shaker-table-3-1.mcap"]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    let line = out
        .lines()
        .find(|l| l.starts_with("clock:"))
        .unwrap_or_else(|| panic!("no clock line:\n{out}"));
    if clock == "unix" {
        assert!(
            line.contains("Unix-epoch seconds; first sample at "),
            "{line}"
        );
        assert!(line.ends_with("Z (UTC)"), "{line}");
    } else {
        assert!(line.contains("seconds on the source's own clock"), "{line}");
    }
}
