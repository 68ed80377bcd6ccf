//! Streaming reads at the process boundary: `info` from the summary,
//! `replay --from-s` by the chunk index, `identify` on a slice, `convert`,
//! and `recover` stepping over a damaged chunk.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rigscope::recording::{EventKind, Recording, SampleBlock, read_recording};

fn rigscope(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope");
    assert!(
        o.status.success(),
        "rigscope {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-stream-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// 20 s of the thesis rig at 1 kHz.
fn simulated(dir: &Path) -> PathBuf {
    let out = dir.join("sim.mcap");
    rigscope(&[
        "simulate",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--excitation",
        "chirp:from_hz=1,to_hz=30,amplitude_m=0.002",
        "--duration-s",
        "20",
        "--rate-hz",
        "1000",
        "--out",
        s(&out),
    ]);
    out
}

fn read(p: &Path) -> Recording {
    read_recording(&std::fs::read(p).unwrap()).unwrap()
}

/// The rows of `blocks` with `lo <= t < hi`, as (t, values).
fn rows(blocks: &[SampleBlock], lo: i64, hi: i64) -> Vec<(i64, Vec<u64>)> {
    let mut out = Vec::new();
    for b in blocks {
        let n = b.values.len() / b.rows().max(1);
        for (k, &t) in b.t_source_ns.iter().enumerate() {
            if (lo..hi).contains(&t) {
                let v = b.values[k * n..(k + 1) * n].iter().map(|x| x.to_bits());
                out.push((t, v.collect()));
            }
        }
    }
    out
}

#[test]
fn replay_from_near_the_end_plays_exactly_the_slice() {
    let dir = scratch("slice");
    let file = simulated(&dir);
    let full = read(&file);
    let t0 = full.blocks[0].t_source_ns[0];
    let out = dir.join("slice.mcap");
    rigscope(&[
        "replay",
        s(&file),
        "--max-speed",
        "--from-s",
        "17.25",
        "--to-s",
        "19.5",
        "--out",
        s(&out),
    ]);
    let slice = read(&out);
    let (lo, hi) = (t0 + 17_250_000_000, t0 + 19_500_000_000);
    assert_eq!(slice.blocks[0].t_source_ns[0], lo);
    assert_eq!(
        rows(&slice.blocks, i64::MIN, i64::MAX),
        rows(&full.blocks, lo, hi)
    );
    assert_eq!(rows(&slice.blocks, i64::MIN, i64::MAX).len(), 2250);
}

#[test]
fn info_from_the_summary_matches_info_from_reading_every_chunk() {
    let dir = scratch("info");
    let file = simulated(&dir);
    // A recovered copy has no rigscope.stats record: info reads it all.
    let copy = dir.join("copy.mcap");
    rigscope(&["recover", s(&file), "--out", s(&copy)]);
    let json = |p: &Path| -> serde_json::Value {
        serde_json::from_slice(&rigscope(&["info", "--json", s(p)]).stdout).unwrap()
    };
    let (fast, slow) = (json(&file), json(&copy));
    assert_eq!(fast["complete"], true);
    assert_eq!(fast["groups"], slow["groups"]);
    for key in [
        "events",
        "drop_events",
        "dropped_samples",
        "chunks",
        "rig_name",
    ] {
        assert_eq!(fast[key], slow[key], "{key}");
    }
    assert_eq!(fast["groups"][0]["rows"], 20_001);
    assert_eq!(fast["groups"][0]["median_step_ns"], 1_000_000);
    assert_eq!(
        fast["bytes"].as_u64(),
        Some(std::fs::metadata(&file).unwrap().len())
    );
}

#[test]
fn identify_on_a_slice_equals_identify_on_the_sliced_file() {
    let dir = scratch("identify");
    let file = simulated(&dir);
    let sliced = dir.join("sliced.mcap");
    rigscope(&[
        "replay",
        s(&file),
        "--max-speed",
        "--from-s",
        "12",
        "--to-s",
        "18",
        "--out",
        s(&sliced),
    ]);
    let fit = |args: &[&str]| -> serde_json::Value {
        let mut all = vec!["identify"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--rig", "rigs/thesis-2dof-halbach.toml", "--format", "json"]);
        serde_json::from_slice(&rigscope(&all).stdout).unwrap()
    };
    let a = fit(&[s(&file), "--from-s", "12", "--to-s", "18"]);
    let b = fit(&[s(&sliced)]);
    assert_eq!(a["parameters"], b["parameters"]);
}

#[test]
fn convert_streams_every_row() {
    let dir = scratch("convert");
    let file = simulated(&dir);
    let csv = dir.join("wide.csv");
    rigscope(&["convert", s(&file), "--out", s(&csv), "--wide"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let full = read(&file);
    assert_eq!(text.lines().count(), 1 + 20_001);
    let first = text.lines().nth(1).unwrap();
    let t0 = full.blocks[0].t_source_ns[0];
    assert!(first.starts_with(&format!("{t0},")), "{first}");
}

/// Offsets and lengths of the chunk records of a file.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        match bytes[pos] {
            0x06 => out.push((pos, len)),
            0x0f => break,
            _ => {}
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn recover_keeps_the_chunks_on_both_sides_of_a_damaged_one() {
    let dir = scratch("recover");
    let file = simulated(&dir);
    let mut bytes = std::fs::read(&file).unwrap();
    let all = chunks(&bytes);
    let (at, len) = all[all.len() / 2];
    bytes[at + len / 2] ^= 0x20;
    let broken = dir.join("broken.mcap");
    std::fs::write(&broken, &bytes).unwrap();
    let fixed = dir.join("fixed.mcap");
    let o = rigscope(&["recover", s(&broken), "--out", s(&fixed)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("lost "), "{text}");
    assert!(text.contains("recorded as a gap event"), "{text}");
    let full = read(&file);
    let r = read(&fixed);
    let kept: usize = r.blocks.iter().map(|b| b.rows()).sum();
    // One chunk is lost, no more. `simulate` fills chunks to 1 MiB
    // (`RecordingOptions::for_file_input`) and closes one after the block
    // that reaches it: at most 1 MiB / (13 values + a time, 8 bytes each)
    // rows plus one 100-row block, about 9,400 of the 20,001 rows.
    assert!(all.len() >= 3, "{} chunks", all.len());
    let most = (1 << 20) / (14 * 8) + 100;
    assert!(
        (20_001 - most..20_001).contains(&kept),
        "kept {kept} of 20001 rows in {} chunks",
        all.len()
    );
    assert_eq!(r.blocks.first(), full.blocks.first());
    assert_eq!(r.blocks.last(), full.blocks.last());
    let gaps: Vec<_> = r
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Gap)
        .collect();
    assert_eq!(gaps.len(), 1, "{:?}", r.events);
}
