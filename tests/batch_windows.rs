//! `identify --batch --window-s` at the process boundary: each recording
//! is streamed window by window (the single-file `--window-s` loop), so a
//! damaged chunk late in a file costs only the windows from it on; each
//! window's row is the single fit of that slice; and the single-file
//! `--window-s --cold-starts --format json` carries the same rows as its
//! `batch_table` (what `examples/spark_identify.py` maps).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-bw-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    dir
}

fn run(args: &[&str], dir: &Path) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run rigscope")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

const RIG: &str = "rigs/quarter-car-road.toml";

/// 120 s of the road rig at 1 kHz (six chunks of 1 MiB) in `runs/a.mcap`,
/// one byte flipped 70 % into it (a chunk of about 60-80 s).
fn damaged(dir: &Path) {
    let o = run(
        &[
            "simulate",
            "--rig",
            repo(RIG).to_str().unwrap(),
            "--excitation",
            "road:class=C,speed_kmh=40,seed=4",
            "--duration-s",
            "120",
            "--rate-hz",
            "1000",
            "--out",
            "runs/a.mcap",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let path = dir.join("runs/a.mcap");
    let mut bytes = std::fs::read(&path).unwrap();
    let at = bytes.len() * 7 / 10;
    bytes[at] ^= 0xff;
    std::fs::write(&path, bytes).unwrap();
}

fn jsonl(path: &Path) -> Vec<serde_json::Value> {
    (std::fs::read_to_string(path).unwrap().lines())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_damaged_chunk_costs_a_windowed_batch_only_the_windows_from_it_on() {
    let dir = scratch("damaged");
    damaged(&dir);
    let rig = repo(RIG);
    let rig = rig.to_str().unwrap();
    let batch = ["identify", "--batch", "runs/*.mcap", "--rig", rig];
    let o = run(
        &[&batch[..], &["--window-s", "10", "--out", "f.jsonl"]].concat(),
        &dir,
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let rows = jsonl(&dir.join("f.jsonl"));
    let (good, bad): (Vec<_>, Vec<_>) = rows.iter().partition(|r| r["error"].is_null());
    // Read whole, the file was one error row: the windows before the
    // damaged chunk are fitted now, each 10 s of it, in order.
    assert!(good.len() >= 4, "{err}\n{rows:?}");
    for (k, r) in good.iter().enumerate() {
        assert_eq!(r["from_s"], serde_json::json!(10.0 * k as f64), "{r}");
        assert_eq!(r["samples"], 10_000, "{r}");
        let k2 = r["k2_n_per_m"].as_f64().unwrap();
        assert!((k2 / 26000.0 - 1.0).abs() < 0.01, "{r}");
    }
    assert_eq!(bad.len(), 1, "{rows:?}");
    let why = bad[0]["error"].as_str().unwrap();
    assert!(why.contains("bad chunk CRC"), "{why}");
    assert!(
        why.contains(&format!("windows from {} s on", 10 * good.len())),
        "{why}"
    );
    assert!(err.contains("failed"), "{err}");
    // A window's row is the single fit of its slice (every window fitted
    // cold, as before windows were streamed).
    let o = run(
        &[
            "identify",
            "runs/a.mcap",
            "--rig",
            rig,
            "--from-s",
            "10",
            "--to-s",
            "20",
            "--format",
            "json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let single: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(single["batch_table"]["rows"][0], *good[1]);
    // The single-file windowed JSON: the same rows, the error row too.
    let o = run(
        &[
            "identify",
            "runs/a.mcap",
            "--rig",
            rig,
            "--window-s",
            "10",
            "--cold-starts",
            "--format",
            "json",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let single: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(single["batch_table"]["rows"], serde_json::json!(rows));
    assert_eq!(single["windows"].as_array().unwrap().len(), good.len());
}
