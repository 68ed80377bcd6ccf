//! A saved live view (`--viewer save=FILE.rrd`) through the binary: a
//! max-speed replay holds every sample of every channel on the `time`
//! timeline (read back with rerun's own decoder), in few chunks; an
//! existing `.rrd` is refused without `--force`; the demo's saved view
//! draws no live estimate from a window the sweep had not yet excited.

use rigscope::recording::read_recording;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

const RECORDING: &str = "recordings/shaker-table-3-1.mcap";

fn rigscope(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("run rigscope")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "rigscope-viewer-save-{}-{name}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Per entity: (time, value) of every scalar on `time`; and the number of
/// data chunks.
fn read_rrd(path: &Path) -> (BTreeMap<String, Vec<(i64, f64)>>, usize) {
    let mut series: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    let scalars = rerun::archetypes::Scalars::descriptor_scalars().component;
    let chunks = common::rrd_chunks(path);
    for (chunk, times) in &chunks {
        if times.is_empty() {
            continue;
        }
        let entity = chunk.entity_path().to_string();
        for (row, values) in chunk.iter_slices::<f64>(scalars).enumerate() {
            let s = series.entry(entity.clone()).or_default();
            s.extend(values.iter().map(|&v| (times[row], v)));
        }
    }
    for s in series.values_mut() {
        s.sort_by_key(|p| p.0);
    }
    (series, chunks.len())
}

#[test]
fn a_max_speed_replay_saved_to_rrd_holds_every_sample_of_every_channel() {
    let dir = scratch("replay");
    let rrd = dir.join("replay.rrd");
    let target = format!("save={}", rrd.display());
    let o = rigscope(&["replay", RECORDING, "--max-speed", "--viewer", &target]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("fell behind"), "{stderr}");
    let rec = read_recording(&std::fs::read(RECORDING).unwrap()).unwrap();
    let (series, chunks) = read_rrd(&rrd);
    let mut checked = 0;
    for (g, group) in rec.groups.iter().enumerate() {
        let n = group.channels.len();
        for (c, ch) in group.channels.iter().enumerate() {
            let expected: Vec<(i64, f64)> = rec
                .blocks
                .iter()
                .filter(|b| usize::from(b.group) == g)
                .flat_map(|b| {
                    b.t_source_ns
                        .iter()
                        .copied()
                        .zip(b.values.chunks(n).map(move |row| row[c]))
                })
                .collect();
            let got = &series[&format!("/signals/{}", ch.name)];
            assert_eq!(got.len(), expected.len(), "{}", ch.name);
            assert!(got == &expected, "{}: samples differ", ch.name);
            checked += expected.len();
        }
    }
    assert!(checked > 100_000, "{checked} samples");
    // The model overlay ran beside it (the recording stores its rig), and
    // everything went out in large chunks.
    assert!(
        series.keys().any(|k| k.starts_with("/model/")),
        "{:?}",
        series.keys()
    );
    assert!(chunks < 500, "{chunks} chunks");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_existing_rrd_is_refused_without_force() {
    let dir = scratch("force");
    let rrd = dir.join("view.rrd");
    std::fs::write(&rrd, b"not a view").unwrap();
    let target = format!("save={}", rrd.display());
    let o = rigscope(&[
        "replay",
        RECORDING,
        "--max-speed",
        "--to-s",
        "1",
        "--viewer",
        &target,
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains(&format!(
            "{} already exists; pass --force to overwrite it",
            rrd.display()
        )),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&rrd).unwrap(), b"not a view");
    let o = rigscope(&[
        "replay",
        RECORDING,
        "--max-speed",
        "--to-s",
        "1",
        "--viewer",
        &target,
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (series, _) = read_rrd(&rrd);
    assert!(!series.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

/// The demo's sweep (1-30 Hz over 30 s) passes the first mode (6.2 Hz)
/// after about 5 s; the fits of its first windows (0-2 s and 0-4 s) are
/// no estimates (bl_tm came out at 25 and 998, truth 2.8) and were drawn
/// as such, setting the panel's scale to 2000. Now each `bl_tm` point in
/// the saved view lies within 50 % of the truth: loose enough that any
/// honest estimate of a window passes (those drawn are within 0.1 %),
/// tight enough that a wild one (a factor of 9 or more here) cannot.
#[test]
fn the_demo_view_draws_no_live_estimate_from_an_unexcited_window() {
    let dir = scratch("demo");
    let rrd = dir.join("demo.rrd");
    let target = format!("save={}", rrd.display());
    let out_dir = dir.join("rec");
    let o = rigscope(&[
        "demo",
        "--max-speed",
        "--viewer",
        &target,
        "--out-dir",
        out_dir.to_str().expect("utf-8 path"),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (series, _) = read_rrd(&rrd);
    let bl = &series["/params/bl_tm/value"];
    assert!(bl.len() >= 10, "{bl:?}");
    for (t, v) in bl {
        assert!(
            (v / 2.8 - 1.0).abs() < 0.5,
            "bl_tm {v} at {} s",
            *t as f64 * 1e-9
        );
    }
    // The held-back fits are counted in the summary, not hidden.
    assert!(
        stdout.contains("estimates held back as unreliable (not drawn)"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Every text line (`TextLog`) of a saved view: (entity, time, text).
fn read_rrd_texts(path: &Path) -> Vec<(String, i64, String)> {
    let text = rerun::archetypes::TextLog::descriptor_text().component;
    let mut out = Vec::new();
    for (chunk, times) in common::rrd_chunks(path) {
        let entity = chunk.entity_path().to_string();
        for (row, lines) in chunk.iter_slices::<String>(text).enumerate() {
            let t = times.get(row).copied().unwrap_or(i64::MIN);
            out.extend(lines.iter().map(|s| (entity.clone(), t, s.to_string())));
        }
    }
    out
}

/// The live road panel of a full-car road test (`rigs/full-car-road.toml`
/// on a class C road at 40 km/h, 30 s: 333 m, segments 0-100, 100-200 and
/// 200-333 m, the last 33 m joined as the report joins them) in a saved
/// view: the speed, each corner's class per segment with its G_d(n0) and
/// its power are the report's (`identify --format json`) within the
/// rounding they are printed with. Before the panel, the view had no
/// `road/` entity at all.
#[test]
fn a_road_tests_saved_view_holds_speed_class_and_power_per_corner_as_the_report() {
    use rigscope::format::sig;
    let dir = scratch("road");
    let rig = concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/full-car-road.toml");
    let (mcap, rrd) = (dir.join("full.mcap"), dir.join("full.rrd"));
    let o = rigscope(&[
        "simulate",
        "--rig",
        rig,
        "--excitation",
        "road:class=C,speed_kmh=40,seed=7",
        "--duration-s",
        "30",
        "--rate-hz",
        "1000",
        "--out",
        mcap.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = rigscope(&[
        "identify",
        mcap.to_str().unwrap(),
        "--rig",
        rig,
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let target = format!("save={}", rrd.display());
    let o = rigscope(&[
        "replay",
        mcap.to_str().unwrap(),
        "--rig",
        rig,
        "--max-speed",
        "--viewer",
        &target,
    ]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{said}");
    let (series, _) = read_rrd(&rrd);
    let texts = read_rrd_texts(&rrd);
    let road = &report["road"];
    let rec = read_recording(&std::fs::read(&mcap).unwrap()).unwrap();
    let mut voltage: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    let channels = &rec.groups[0].channels;
    for b in &rec.blocks {
        for (c, ch) in channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.quantity == "voltage")
        {
            let column = b
                .t_source_ns
                .iter()
                .copied()
                .zip(b.column(c, channels.len()));
            voltage.entry(ch.name.clone()).or_default().extend(column);
        }
    }
    // The speed: about 40 km/h (0.1 km/h of noise), its mean the report's.
    let speed = series.get("/road/speed").expect("road/speed");
    assert!(speed.len() > 100, "{}", speed.len());
    let mean = speed.iter().map(|p| p.1).sum::<f64>() / speed.len() as f64;
    let want = road["car"]["mean_speed_kmh"].as_f64().unwrap();
    assert!((mean - want).abs() < 0.05, "{mean} km/h against {want}");
    let labels = [
        ("fl", "front left"),
        ("fr", "front right"),
        ("rl", "rear left"),
        ("rr", "rear right"),
    ];
    let corners = road["corners"].as_array().unwrap();
    assert_eq!(corners.len(), 4);
    for (c, (leaf, label)) in corners.iter().zip(labels) {
        assert_eq!(c["corner"], leaf);
        let log: Vec<&str> = (texts.iter())
            .filter(|(e, _, t)| e == "/road/segments" && t.starts_with(label))
            .map(|(_, _, t)| t.as_str())
            .collect();
        let class = &series[&format!("/road/class/{leaf}")];
        let segments = c["segments"].as_array().unwrap();
        assert_eq!(segments.len(), 3, "{c}");
        for s in segments {
            let letter = s["class"].as_str().unwrap();
            let line = format!(
                "{label} {:.0}-{:.0} m: class {letter}, G_d(n0) {} m^3",
                s["from_m"].as_f64().unwrap(),
                s["to_m"].as_f64().unwrap(),
                sig(s["gd_n0_m3"].as_f64().unwrap(), 2)
            );
            assert!(
                log.iter().any(|l| l.starts_with(&line)),
                "{line} in {log:#?}"
            );
            let index = ("ABCDEFGH".find(letter).unwrap() + 1) as f64;
            assert!(class.iter().any(|p| p.1 == index), "{leaf}: {class:?}");
        }
        // The whole drive's power and energy per km, as the report's.
        let total = format!(
            "{label}: {:.0} m, 30001 samples, mean power {} W, {} J/km",
            c["distance_m"].as_f64().unwrap(),
            sig(c["mean_power_w"].as_f64().unwrap(), 3),
            sig(c["energy_j_per_km"].as_f64().unwrap(), 3)
        );
        assert!(log.contains(&total.as_str()), "{total} in {log:#?}");
        // The power once a block: the mean of u^2 / R (113 ohm) over the
        // last second of the recorded voltage.
        let power = &series[&format!("/road/power/{leaf}")];
        assert!(power.len() > 500, "{}", power.len());
        let volts = &voltage[&format!("v_load_{leaf}")];
        for &(t, p) in power.iter().filter(|p| p.0 >= 1_000_000_000) {
            let end = volts.partition_point(|v| v.0 <= t);
            let want = volts[end - 1000..end]
                .iter()
                .map(|v| v.1 * v.1 / 113.0)
                .sum::<f64>()
                / 1000.0;
            assert!(
                (p / want - 1.0).abs() < 1e-9,
                "{leaf} at {t} ns: {p} W against {want}"
            );
        }
    }
    // The car's: the corners' sum.
    let car = &series["/road/power/car"];
    assert_eq!(car.len(), series["/road/power/fl"].len());
    for (k, &(t, p)) in car.iter().enumerate() {
        let sum: f64 = labels
            .iter()
            .map(|(l, _)| series[&format!("/road/power/{l}")][k].1)
            .sum();
        assert!(
            (p / sum - 1.0).abs() < 1e-12,
            "car at {t} ns: {p} against {sum}"
        );
    }
    // Per corner 0-100, 100-200, 200-300 m, and 200-333 m again with the
    // last 33 m joined.
    assert!(said.contains("road panel: 16 segments"), "{said}");
    std::fs::remove_dir_all(&dir).ok();
}
