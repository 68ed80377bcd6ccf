//! `identify --window-s` at the process boundary: a recording whose Bl
//! steps half way (two simulations joined, with a gap between them and a
//! slow temperature channel on its own clock) is fitted window by window;
//! each half's Bl comes back within 0.2 % in its window, the windows in
//! the gap are rows with their reason and the exit code says so. Without
//! `--window-s`, a recording over `--max-fit-samples` is refused.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rigscope::recording::{
    ChannelGroup, ChannelInfo, RecordingOptions, RecordingWriter, SampleBlock, read_recording,
};

fn rigscope(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

fn ok(args: &[&str]) -> Output {
    let o = rigscope(args);
    assert!(
        o.status.success(),
        "rigscope {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-windows-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const RIG: &str = "rigs/thesis-2dof-halbach.toml";
const BL: [f64; 2] = [2.8, 3.4];

/// 20 s of the thesis rig at 1 kHz with Bl = `bl`.
fn simulated(dir: &Path, bl: f64) -> PathBuf {
    let out = dir.join(format!("bl-{bl}.mcap"));
    ok(&[
        "simulate",
        "--rig",
        RIG,
        "--set",
        &format!("harvester.bl_tm={bl}"),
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

/// The two simulations one after the other, the second `gap_s` after the
/// first ends, plus group `thermo`: a coil temperature at 10 Hz, 20 C
/// during the first and 40 C during the second.
fn joined(dir: &Path, gap_s: f64) -> PathBuf {
    let parts: Vec<_> = BL
        .iter()
        .map(|&bl| read_recording(&std::fs::read(simulated(dir, bl)).unwrap()).unwrap())
        .collect();
    let mut groups = parts[0].groups.clone();
    assert_eq!(groups.len(), 1, "{groups:?}");
    groups.push(ChannelGroup {
        name: "thermo".into(),
        channels: vec![ChannelInfo::new("coil", "temperature", "C")],
    });
    let out = dir.join("joined.mcap");
    let file = std::fs::File::create(&out).unwrap();
    let mut w =
        RecordingWriter::new(file, &groups, &parts[0].meta, RecordingOptions::default()).unwrap();
    let t0 = parts[0].blocks[0].t_source_ns[0];
    let shift = 20_000_000_000 + (gap_s * 1e9) as i64;
    let mut seq = 0;
    for (half, part) in parts.iter().enumerate() {
        let offset = half as i64 * shift;
        // Each half's first 20 s: 20000 rows, the next half's first row
        // one step after its last.
        for b in &part.blocks {
            let mut b = b.clone();
            let keep = b.t_source_ns.partition_point(|&t| t < t0 + 20_000_000_000);
            let width = b.values.len() / b.rows().max(1);
            b.t_source_ns.truncate(keep);
            b.values.truncate(keep * width);
            if keep == 0 {
                continue;
            }
            b.t_source_ns.iter_mut().for_each(|t| *t += offset);
            b.first_seq = seq;
            seq += b.rows() as u64;
            w.write_block(&b).unwrap();
        }
        let mut temp = SampleBlock::new(1, half as u64 * 200, 0);
        for k in 0..200 {
            temp.push_row(t0 + offset + k * 100_000_000, &[20.0 + 20.0 * half as f64]);
        }
        w.write_block(&temp).unwrap();
    }
    w.finish().unwrap();
    out
}

#[test]
fn windows_recover_each_half_of_a_bl_step_and_report_the_gap() {
    let dir = scratch("step");
    let file = joined(&dir, 40.0);
    let o = rigscope(&[
        "identify",
        s(&file),
        "--rig",
        RIG,
        "--window-s",
        "20",
        "--format",
        "json",
    ]);
    // Windows 2 and 3 lie in the gap: the run fails, and says which.
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("2 of 4 windows"), "{err}");
    assert!(err.contains("temperature: the mean of coil"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let windows = v["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 4, "{v}");
    let spans: Vec<(f64, f64)> = windows
        .iter()
        .map(|w| (w["from_s"].as_f64().unwrap(), w["to_s"].as_f64().unwrap()))
        .collect();
    assert_eq!(
        spans,
        [(0.0, 20.0), (20.0, 40.0), (40.0, 60.0), (60.0, 80.0)]
    );
    for w in &windows[1..3] {
        assert!(w["parameters"].is_null() && w["fit"].is_null(), "{w}");
        assert!(w["error"].as_str().unwrap().contains("no samples"), "{w}");
    }
    for (w, (bl, temp)) in [&windows[0], &windows[3]]
        .into_iter()
        .zip([(BL[0], 20.0), (BL[1], 40.0)])
    {
        // Within 0.2 %: `simulate` and the fitter discretise differently,
        // and on its (noise-free) output that bias is wider than the
        // interval; the interval check is the unit test's, on data made
        // independently at 10 times the rate (`identify::windows`).
        let p = &w["parameters"]["bl_tm"];
        let value = p["value"].as_f64().unwrap();
        assert!((value / bl - 1.0).abs() < 0.002, "{w}");
        assert!(p["ci95"][0].as_f64().unwrap() <= value, "{w}");
        assert!(w["fit"]["converged"].as_bool().unwrap(), "{w}");
        assert!(w["fit"]["nrmse"].as_object().unwrap().len() >= 2, "{w}");
        assert_eq!(w["temperature"]["mean"].as_f64(), Some(temp), "{w}");
        assert!(w["error"].is_null(), "{w}");
        // After a failed window the fit starts cold.
        assert_eq!(w["warm_start"], false, "{w}");
    }
}

#[test]
fn csv_rows_and_warm_starts_on_overlapping_windows() {
    let dir = scratch("csv");
    let file = joined(&dir, 0.0);
    let o = ok(&[
        "identify",
        s(&file),
        "--rig",
        RIG,
        "--window-s",
        "20",
        "--step-s",
        "10",
        "--to-s",
        "40",
        "--format",
        "csv",
    ]);
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(&header[..3], ["from_s", "to_s", "samples"]);
    for col in [
        "bl_tm",
        "bl_tm_std",
        "bl_tm_ci95_low",
        "bl_tm_ci95_high",
        "temperature_mean",
    ] {
        assert!(header.contains(&col), "{col}: {header:?}");
    }
    // [0, 20), [10, 30), [20, 40), [30, 40).
    assert_eq!(lines.len(), 5, "{text}");
    let at = |row: &str, col: &str| -> String {
        let i = header.iter().position(|h| *h == col).unwrap();
        row.split(',').nth(i).unwrap().to_string()
    };
    for row in &lines[1..] {
        assert_eq!(row.split(',').count(), header.len(), "{row}");
        assert_eq!(at(row, "error"), "", "{row}");
    }
    assert_eq!(at(lines[1], "warm_start"), "false");
    assert_eq!(at(lines[2], "warm_start"), "true");
    let bl = |row: &str| at(row, "bl_tm").parse::<f64>().unwrap();
    assert!((bl(lines[1]) / BL[0] - 1.0).abs() < 0.01, "{}", lines[1]);
    assert!((bl(lines[3]) / BL[1] - 1.0).abs() < 0.01, "{}", lines[3]);
    assert_eq!(at(lines[1], "temperature_mean"), "20");
    assert_eq!(at(lines[3], "temperature_mean"), "40");
    assert_eq!(at(lines[4], "to_s"), "40");
}

#[test]
fn one_fit_over_the_sample_limit_is_refused_with_the_way_out() {
    let dir = scratch("limit");
    let file = simulated(&dir, BL[0]);
    let o = rigscope(&[
        "identify",
        s(&file),
        "--rig",
        RIG,
        "--max-fit-samples",
        "5000",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in [
        "5000 samples",
        "--window-s",
        "--from-s/--to-s",
        "5.000 s at 1000 Hz",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    // A slice under the limit is fitted.
    ok(&[
        "identify",
        s(&file),
        "--rig",
        RIG,
        "--max-fit-samples",
        "5000",
        "--from-s",
        "5",
        "--to-s",
        "9",
    ]);
    // The default: 1e6 values, 100000 samples of the simulation's 10
    // outputs; 110 s at 1 kHz is over it.
    let long = dir.join("long.mcap");
    ok(&[
        "simulate",
        "--rig",
        RIG,
        "--excitation",
        "chirp:from_hz=1,to_hz=30,amplitude_m=0.002",
        "--duration-s",
        "110",
        "--rate-hz",
        "1000",
        "--out",
        s(&long),
    ]);
    let o = rigscope(&["identify", s(&long), "--rig", RIG]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("more than 100000 samples") && err.contains("10 output channels"),
        "{err}"
    );
    let o = rigscope(&["identify", s(&file), "--rig", RIG, "--format", "csv"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--window-s"));
}
