//! The stepped-sine example replayed into a saved live view: the view
//! holds, as each dwell ends, one FRF point per step over each FRF panel
//! with the values the report gives (`rigscope report --format json`),
//! one damper loop per step in each Loops panel (the report's last
//! cycle), and a note per step; read back with rerun's own decoder.

use rerun::archetypes::{LineStrips2D, Points2D, TextLog};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

mod common;

const RECORDING: &str = "recordings/stepped-sine.mcap";
const RIG: &str = "recordings/thesis-2dof-lab.toml";

fn rigscope(args: &[&str]) -> std::process::Output {
    let o = Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("run rigscope");
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Per entity, its newest row (by `time`, then by order): the labels of
/// its points or strips, and its strips' lengths; and every text.
#[derive(Default)]
struct Saved {
    labels: BTreeMap<String, (i64, Vec<String>)>,
    strips: BTreeMap<String, (i64, Vec<usize>)>,
    texts: Vec<String>,
}

fn read(path: &Path) -> Saved {
    let mut saved = Saved::default();
    let point_labels = Points2D::descriptor_labels().component;
    let strips = LineStrips2D::descriptor_strips().component;
    let text = TextLog::descriptor_text().component;
    for (chunk, times) in common::rrd_chunks(path) {
        let entity = chunk.entity_path().to_string();
        let time = |row: usize| times.get(row).copied().unwrap_or(i64::MIN);
        for (row, l) in chunk.iter_slices::<String>(point_labels).enumerate() {
            let newest = saved
                .labels
                .get(&entity)
                .is_none_or(|(t, _)| time(row) >= *t);
            if newest {
                let l = l.iter().map(|s| s.to_string()).collect();
                saved.labels.insert(entity.clone(), (time(row), l));
            }
        }
        for (row, s) in chunk.iter_slices::<&[[f32; 2]]>(strips).enumerate() {
            let newest = saved
                .strips
                .get(&entity)
                .is_none_or(|(t, _)| time(row) >= *t);
            if newest {
                let lens = s.iter().map(|s| s.len()).collect();
                saved.strips.insert(entity.clone(), (time(row), lens));
            }
        }
        for t in chunk.iter_slices::<String>(text) {
            saved.texts.extend(t.iter().map(|s| s.to_string()));
        }
    }
    saved
}

/// "step 3, 9.000 Hz: |H| 4259.2 ± 1.83 per m" -> (3, 9.0, 4259.2, 1.83);
/// the phase's "step 3, 9.000 Hz: 1.712 ± 0.030 deg" likewise.
fn parse(label: &str) -> (usize, f64, f64, f64) {
    let words: Vec<&str> = label
        .split([' ', ','])
        .filter(|w| !w.is_empty() && *w != "|H|")
        .collect();
    let num = |i: usize| words[i].trim_end_matches(':').parse::<f64>().unwrap();
    (words[1].parse().unwrap(), num(2), num(4), num(6))
}

fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * b.abs() + abs
}

#[test]
fn a_saved_view_of_the_stepped_sine_holds_the_reports_steps_and_loops() {
    let dir = std::env::temp_dir().join(format!("rigscope-viewer-dwells-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("stepped.rrd");
    let target = format!("save={}", rrd.display());
    let o = rigscope(&[
        "replay",
        RECORDING,
        "--max-speed",
        "--viewer",
        &target,
        "--force",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    let report = rigscope(&["report", RECORDING, "--rig", RIG, "--format", "json"]);
    let report: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    let segments: Vec<&serde_json::Value> = report["segments"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["kind"] == "sine")
        .collect();
    assert_eq!(segments.len(), 8);
    let saved = read(&rrd);
    // The FRF panels: the overlay's channels (the model predicts them).
    let mut checked = 0;
    for ch in ["a_top", "x_rel", "f_coil", "v_load"] {
        let mag = &saved.labels[&format!("/frf/{ch}/magnitude/steps")].1;
        let phase = &saved.labels[&format!("/frf/{ch}/phase/steps")].1;
        assert_eq!(mag.len(), segments.len(), "{ch}: {mag:?}");
        assert_eq!(phase.len(), segments.len(), "{ch}: {phase:?}");
        for (k, s) in segments.iter().enumerate() {
            let p = &s["frf"][ch];
            let (step, f, m, std) = parse(&mag[k]);
            assert_eq!(step, k + 1);
            let want = |key: &str| p[key].as_f64().unwrap();
            assert!(
                close(f, s["freq_hz"].as_f64().unwrap(), 0.0, 5e-4),
                "{}",
                mag[k]
            );
            // Printed to 5 and 3 significant figures.
            assert!(
                close(m, want("magnitude"), 1e-4, 0.0),
                "{ch}: {} vs {p}",
                mag[k]
            );
            assert!(
                close(std, want("std"), 5e-3, 0.0),
                "{ch}: {} vs {p}",
                mag[k]
            );
            let (_, _, ph, ph_std) = parse(&phase[k]);
            assert!(
                close(ph, want("phase_deg"), 0.0, 5e-4),
                "{ch}: {} vs {p}",
                phase[k]
            );
            assert!(
                close(ph_std, want("phase_std_deg"), 0.0, 5e-4),
                "{}",
                phase[k]
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 4 * 8);
    // The Loops panels: one strip per step, the report's last cycle.
    for part in ["force_displacement", "force_velocity"] {
        let steps: Vec<(&String, &(i64, Vec<usize>))> = saved
            .strips
            .iter()
            .filter(|(e, _)| e.starts_with(&format!("/loops/{part}/steps/")))
            .collect();
        assert_eq!(
            steps.len(),
            segments.len(),
            "{part}: {:?}",
            saved.strips.keys()
        );
        for ((_, (_, lens)), s) in steps.iter().zip(&segments) {
            let points = s["loop_points"].as_array().unwrap().len();
            assert_eq!(lens, &vec![points], "{part}");
        }
        assert!(
            saved
                .strips
                .contains_key(&format!("/loops/{part}/axes/lines"))
        );
    }
    // A note per step, with the report's c_eq (4 figures).
    let notes: Vec<&String> = saved
        .texts
        .iter()
        .filter(|t| t.starts_with("step "))
        .collect();
    assert_eq!(notes.len(), segments.len(), "{notes:?}");
    for (n, s) in notes.iter().zip(&segments) {
        let c = s["c_eq_ns_per_m"].as_f64().unwrap();
        let shown: f64 = n
            .split("c_eq ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(close(shown, c, 5e-4, 0.0), "{n} vs {c}");
    }
    assert!(
        stderr.contains("8 dwell(s) reduced, 8 loop(s) drawn"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
