//! The real binary at the process boundary: flags, formats, errors, files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rigscope(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh, empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn frf_csv_columns_start_as_documented() {
    let o = rigscope(&[
        "frf",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--amplitude-m",
        "0.002",
        "--format",
        "csv",
        "--points",
        "50",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("freq_hz,voltage_v,power_w,"), "{header}");
    assert_eq!(lines.count(), 50);
    for col in [
        "current_a",
        "relative_displacement_m",
        "top_acceleration_m_per_s2",
        "bottom_acceleration_m_per_s2",
        "force_n",
    ] {
        assert!(header.split(',').any(|c| c == col), "no {col} in {header}");
    }
}

#[test]
fn frf_json_has_resonances_and_column_arrays() {
    let o = rigscope(&[
        "frf",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--amplitude-m",
        "0.002",
        "--format",
        "json",
        "--points",
        "40",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let res = v["resonances"].as_array().unwrap();
    assert_eq!(res.len(), 2);
    let f0 = res[0]["freq_hz"].as_f64().unwrap();
    assert!((f0 - 6.2).abs() < 0.2, "{f0}");
    assert!(res[0]["power_w"].as_f64().unwrap() > 0.02);
    assert!(res[0]["voltage_v"].as_f64().unwrap() > 0.0);
    assert_eq!(v["freq_hz"].as_array().unwrap().len(), 40);
    assert_eq!(v["power_w"].as_array().unwrap().len(), 40);
}

#[test]
fn frf_table_and_set_override() {
    let base = rigscope(&[
        "frf",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--amplitude-m",
        "0.002",
        "--format",
        "json",
        "--points",
        "2",
    ]);
    let strong = rigscope(&[
        "frf",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--amplitude-m",
        "0.002",
        "--format",
        "json",
        "--points",
        "2",
        "--set",
        "harvester.bl_tm=28",
    ]);
    assert!(strong.status.success(), "{}", stderr(&strong));
    let p = |o: &Output| {
        serde_json::from_str::<serde_json::Value>(&stdout(o)).unwrap()["resonances"][0]["power_w"]
            .as_f64()
            .unwrap()
    };
    // Ten times Bl: more power at the first peak (Fig 3.12: 585 -> 5850 turns).
    assert!(
        p(&strong) > 5.0 * p(&base),
        "{} vs {}",
        p(&strong),
        p(&base)
    );
    let table = rigscope(&[
        "frf",
        "--rig",
        "thesis-2dof-halbach",
        "--amplitude-m",
        "0.002",
    ]);
    assert!(table.status.success(), "{}", stderr(&table));
    assert!(stdout(&table).contains("resonances"), "{}", stdout(&table));
}

#[test]
fn bad_rig_key_names_file_line_and_hint() {
    let dir = scratch("badkey");
    let path = dir.join("bad.toml");
    let text = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml")
        .unwrap()
        .replace("bl_tm = 2.8", "bl_t = 2.8");
    std::fs::write(&path, text).unwrap();
    let o = rigscope(&["frf", "--rig", s(&path), "--amplitude-m", "0.002"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("bad.toml:"), "{err}");
    assert!(err.contains("bl_t"), "{err}");
    assert!(err.contains("bl_tm"), "no hint in {err}");
}

#[test]
fn bad_override_and_bad_spec_say_what_is_accepted() {
    let o = rigscope(&[
        "frf",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--amplitude-m",
        "0.002",
        "--set",
        "harvester.load_resistance_ohm=0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--set harvester.load_resistance_ohm=0"),
        "{}",
        stderr(&o)
    );
    let dir = scratch("badspec");
    let out = dir.join("x.csv");
    let o = rigscope(&[
        "simulate",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--excitation",
        "sine:freq=9",
        "--duration-s",
        "1",
        "--rate-hz",
        "100",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("freq_hz") && err.contains("chirp:") && err.contains("road:"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn simulate_writes_csv_and_refuses_to_overwrite() {
    let dir = scratch("simulate");
    let out = dir.join("sine.csv");
    let args = [
        "simulate",
        "--rig",
        "rigs/quarter-car-direct.toml",
        "--excitation",
        "sine:freq_hz=9.65,amplitude_m=0.035",
        "--duration-s",
        "2",
        "--rate-hz",
        "500",
        "--out",
        s(&out),
    ];
    let o = rigscope(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("time_s,voltage_v,power_w,")
    );
    assert_eq!(lines.count(), 1001);
    let again = rigscope(&args);
    assert_eq!(again.status.code(), Some(1));
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
    let mut forced: Vec<&str> = args.to_vec();
    forced.push("--force");
    assert!(rigscope(&forced).status.success());
}

#[test]
fn simulate_vehicle_on_a_road() {
    let dir = scratch("road");
    let out = dir.join("road.csv");
    let o = rigscope(&[
        "simulate",
        "--rig",
        "rigs/full-car-indirect.toml",
        "--excitation",
        "road:class=C,speed_kmh=20,seed=7",
        "--duration-s",
        "3",
        "--rate-hz",
        "200",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let header = text.lines().next().unwrap();
    for col in [
        "power_total_w",
        "voltage_v_fl",
        "power_w_rr",
        "base_displacement_m_rl",
        "pitch_rad",
        "roll_rad",
    ] {
        assert!(header.split(',').any(|c| c == col), "no {col} in {header}");
    }
}

#[test]
fn demo_records_and_summarises() {
    let dir = scratch("demo");
    let rrd = dir.join("view.rrd");
    let o = rigscope(&[
        "demo",
        "--duration-s",
        "3",
        "--rate-hz",
        "500",
        "--max-speed",
        "--viewer",
        &format!("save={}", s(&rrd)),
        "--out-dir",
        s(&dir),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("harvested energy"), "{text}");
    assert!(
        std::fs::metadata(&rrd).unwrap().len() > 1000,
        "the live view was saved"
    );
    let files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(
        files
            .iter()
            .any(|f| f.starts_with("demo-") && f.ends_with(".mcap")),
        "{files:?}"
    );
}

#[test]
fn help_has_examples() {
    for cmd in ["frf", "simulate", "demo", "bench"] {
        let o = rigscope(&[cmd, "--help"]);
        assert!(o.status.success());
        assert!(
            stdout(&o).contains("Examples:"),
            "{cmd} --help has no examples"
        );
    }
}

#[test]
fn identify_the_example_recording_from_a_wrong_rig() {
    let dir = scratch("identify");
    let fitted = dir.join("fitted.toml");
    let o = rigscope(&[
        "identify",
        "recordings/shaker-table-3-1.mcap",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--format",
        "json",
        "--set",
        "harvester.bl_tm=7.5",
        "--set",
        "model.k2_n_per_m=3500",
        "--set",
        "model.c2_ns_per_m=140",
        "--set",
        "model.c1_ns_per_m=5",
        "--write-rig",
        s(&fitted),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // The recording's truth is thesis Table 3.1 (its attached rig.toml).
    for (key, truth) in [
        ("bl_tm", 2.8),
        ("c1_ns_per_m", 12.0),
        ("c2_ns_per_m", 50.0),
        ("k1_n_per_m", 9188.0),
        ("k2_n_per_m", 8666.0),
    ] {
        let p = &v["parameters"][key];
        let value = p["value"].as_f64().unwrap();
        assert!(
            (value - truth).abs() < 0.005 * truth,
            "{key} = {value}, truth {truth}"
        );
        assert!(p["ci95"][0].as_f64().unwrap() < value && value < p["ci95"][1].as_f64().unwrap());
    }
    assert_eq!(v["fit"]["converged"], true);
    assert!(
        v["fit"]["nrmse"]["v_load"].as_f64().unwrap() < 0.1,
        "{}",
        v["fit"]["nrmse"]
    );
    assert_eq!(
        v["modal"]["natural_frequencies_hz"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert_eq!(v["correlation"].as_array().unwrap().len(), 5);
    // The written rig parses and carries the fitted values with intervals.
    let text = std::fs::read_to_string(&fitted).unwrap();
    assert!(text.contains("95 % interval"), "{text}");
    let back = rigscope(&[
        "frf",
        "--rig",
        s(&fitted),
        "--amplitude-m",
        "0.002",
        "--format",
        "json",
        "--points",
        "2",
    ]);
    assert!(back.status.success(), "{}", stderr(&back));
}

#[test]
fn identify_without_a_base_channel_says_so() {
    let dir = scratch("nobase");
    let rec = dir.join("x.mcap");
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap()
        + "\n[[channel]]\nname = \"v\"\nquantity = \"voltage\"\nunit = \"V\"\n";
    std::fs::write(&rig, text).unwrap();
    let o = rigscope(&[
        "simulate",
        "--rig",
        s(&rig),
        "--excitation",
        "sine:freq_hz=6,amplitude_m=0.002",
        "--duration-s",
        "2",
        "--rate-hz",
        "500",
        "--out",
        s(&rec),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = rigscope(&["identify", s(&rec), "--rig", s(&rig)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("base_displacement"), "{}", stderr(&o));
}

#[test]
fn every_shipped_rig_is_built_in_by_name() {
    for entry in std::fs::read_dir("rigs").unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        let o = Command::new(env!("CARGO_BIN_EXE_rigscope"))
            .args([
                "frf",
                "--rig",
                &name,
                "--amplitude-m",
                "0.001",
                "--format",
                "json",
                "--points",
                "2",
            ])
            .current_dir(std::env::temp_dir())
            .output()
            .unwrap();
        // A rig for pure logging has no model: frf says so (by name).
        let text = std::fs::read_to_string(&path).unwrap();
        if !text.lines().any(|l| l.trim() == "[model]") {
            assert!(
                stderr(&o).contains(&format!("rig <built-in {name}> has no [model] table")),
                "built-in {name}: {}",
                stderr(&o)
            );
            continue;
        }
        assert!(o.status.success(), "built-in {name}: {}", stderr(&o));
    }
}

/// Thesis Table 3.1: the truth of the example recording and the demo rig.
const TABLE_3_1: [(&str, f64); 5] = [
    ("bl_tm", 2.8),
    ("c1_ns_per_m", 12.0),
    ("c2_ns_per_m", 50.0),
    ("k1_n_per_m", 9188.0),
    ("k2_n_per_m", 8666.0),
];

/// The live fit's final estimate stored in a recording, checked against
/// Table 3.1 within `tolerance` (relative).
fn assert_recorded_estimate(recording: &Path, tolerance: f64) {
    let o = rigscope(&["info", s(recording), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let id = &v["identification"];
    assert!(
        id["history"].as_array().is_some_and(|h| !h.is_empty()),
        "{id}"
    );
    for (key, truth) in TABLE_3_1 {
        let value = id["final"]["parameters"][key]["value"].as_f64().unwrap();
        assert!(
            (value / truth - 1.0).abs() < tolerance,
            "{key} = {value}, truth {truth}"
        );
    }
    let text = stdout(&rigscope(&["info", s(recording)]));
    assert!(text.contains("identified live (window"), "{text}");
}

#[test]
fn demo_identifies_live_from_deliberately_wrong_values() {
    let dir = scratch("demo-identify");
    let o = rigscope(&[
        "demo",
        "--duration-s",
        "20",
        "--max-speed",
        "--viewer",
        "none",
        "--out-dir",
        s(&dir),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("starting from deliberately wrong values: bl_tm 5.600 (truth 2.800)"),
        "{text}"
    );
    // The closing summary: one line per parameter ending in its error.
    let errors: Vec<f64> = text
        .lines()
        .skip_while(|l| !l.starts_with("live identification:"))
        .filter(|l| l.trim_end().ends_with('%') && !l.contains("interval"))
        .map(|l| {
            let words: Vec<&str> = l.split_whitespace().collect();
            words[words.len() - 2].parse::<f64>().unwrap()
        })
        .collect();
    assert_eq!(errors.len(), 5, "{text}");
    assert!(errors.iter().all(|e| e.abs() < 0.5), "{errors:?}\n{text}");
    let recording = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    assert_recorded_estimate(&recording, 0.005);
}

#[test]
fn replay_identifies_live_and_records_the_estimate() {
    let dir = scratch("replay-identify");
    let out = dir.join("again.mcap");
    let o = rigscope(&[
        "replay",
        "recordings/shaker-table-3-1.mcap",
        "--max-speed",
        "--identify",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--set",
        "harvester.bl_tm=6",
        "--set",
        "model.k2_n_per_m=4000",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("final window 20.0-30.0 s"), "{text}");
    assert_recorded_estimate(&out, 0.005);
}

#[test]
fn live_fit_flags_are_checked_before_anything_runs() {
    let o = rigscope(&[
        "record",
        "--rig",
        "thesis-2dof-shaker",
        "--out",
        "/tmp/never.mcap",
        "--fit",
        "bl_tm",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--identify"), "{}", stderr(&o));
    let o = rigscope(&[
        "record",
        "--rig",
        "thesis-2dof-shaker",
        "--out",
        "/tmp/never.mcap",
        "--identify",
        "--fit",
        "no_such_key",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("--fit no_such_key") && e.contains("k1_n_per_m"),
        "{e}"
    );
    assert!(!Path::new("/tmp/never.mcap").exists());
}

#[test]
fn identify_draws_the_fitted_model_over_the_recording() {
    let dir = scratch("identify-view");
    let rrd = dir.join("fit.rrd");
    let o = rigscope(&[
        "identify",
        "recordings/shaker-table-3-1.mcap",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
        "--viewer",
        &format!("save={}", s(&rrd)),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("fitted model over the data"),
        "{}",
        stdout(&o)
    );
    // 30 s of four channels at 1 kHz plus the overlays: well over 500 kB.
    let size = std::fs::metadata(&rrd).unwrap().len();
    assert!(size > 500_000, "{size} bytes");
    assert!(stderr(&o).contains("0 dropped"), "{}", stderr(&o));
}

/// A 2-DOF mass-spring-damper (thesis Table 3.1 masses and springs, light
/// dashpots so that both modes are resonances half-power can read) struck
/// on the top mass by a hammer: 8 ms half-sine pulses, six hits of
/// different strength 10 s apart, at 1 kHz with 1 % noise on every
/// channel. The response is the exact zero-order-hold discretisation at
/// 20 kHz (force at each step's midpoint) sampled every 20th step. Returns
/// the CSV text and each mode's (natural frequency, loss factor) from the
/// eigenvalues of the state matrix (loss factor = 2 zeta, eq 3.9).
fn impact_test_csv() -> (String, Vec<(f64, f64)>) {
    use nalgebra::{DMatrix, DVector};
    use rand::{RngExt, SeedableRng};
    let (m1, m2, k1, k2, c1, c2) = (3.99, 1.59, 9188.0, 8666.0, 15.0, 2.0);
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        -(k1 + k2) / m1, k2 / m1, -(c1 + c2) / m1, c2 / m1,
        k2 / m2, -k2 / m2, c2 / m2, -c2 / m2,
    ]);
    let mut modes: Vec<(f64, f64)> = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 0.0)
        .map(|l| {
            (
                l.norm() / (2.0 * std::f64::consts::PI),
                -2.0 * l.re / l.norm(),
            )
        })
        .collect();
    modes.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (fine, every) = (20_000.0, 20);
    let h = 1.0 / fine;
    let mut aug = DMatrix::zeros(5, 5);
    aug.view_mut((0, 0), (4, 4)).copy_from(&(&a * h));
    aug[(3, 4)] = h / m2;
    let e = aug.exp();
    let phi = e.view((0, 0), (4, 4)).into_owned();
    let gamma: DVector<f64> = e.view((0, 4), (4, 1)).column(0).into_owned();
    let (width, spacing) = (0.008, 10.0);
    let strength = [100.0, 70.0, 130.0, 90.0, 110.0, 80.0];
    let force = |t: f64| {
        let i = ((t - 1.0) / spacing).floor();
        let s = t - 1.0 - i * spacing;
        if i < 0.0 || i as usize >= strength.len() || s >= width {
            return 0.0;
        }
        strength[i as usize] * (std::f64::consts::PI * s / width).sin()
    };
    let samples = 61_000;
    let mut x = DVector::zeros(4);
    let mut rows = Vec::with_capacity(samples);
    for k in 0..samples {
        let t = k as f64 / 1000.0;
        let f = force(t);
        let a1 = (-(k1 + k2) * x[0] + k2 * x[1] - (c1 + c2) * x[2] + c2 * x[3]) / m1;
        let a2 = (k2 * x[0] - k2 * x[1] + c2 * x[2] - c2 * x[3] + f) / m2;
        rows.push([t, f, a1, a2]);
        for j in 0..every {
            let u = force(t + (j as f64 + 0.5) * h);
            x = &phi * &x + &gamma * u;
        }
    }
    // Uniform noise with an RMS of 1 % of each channel's peak.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut text = String::from("t_s,f_hammer,a_bottom,a_top\n");
    let peaks: Vec<f64> = (1..4)
        .map(|c| rows.iter().fold(0.0, |m: f64, r| m.max(r[c].abs())))
        .collect();
    for r in &rows {
        let mut line = format!("{:.6}", r[0]);
        for c in 1..4 {
            let noise = 0.01 * 3f64.sqrt() * peaks[c - 1] * rng.random_range(-1.0..1.0);
            line.push_str(&format!(",{:.9e}", r[c] + noise));
        }
        text.push_str(&line);
        text.push('\n');
    }
    (text, modes)
}

const HAMMER_CHANNELS: &str = "\n[source]\nkind = \"file\"\npath = \"hammer.csv\"\ntime_field = \"t_s\"\n\
    \n[[channel]]\nname = \"f_hammer\"\nquantity = \"impact_force\"\nunit = \"N\"\nfield = \"f_hammer\"\n\
    \n[[channel]]\nname = \"a_bottom\"\nquantity = \"bottom_acceleration\"\nunit = \"m/s^2\"\nfield = \"a_bottom\"\n\
    \n[[channel]]\nname = \"a_top\"\nquantity = \"top_acceleration\"\nunit = \"m/s^2\"\nfield = \"a_top\"\n";

#[test]
fn identify_modal_reads_natural_frequencies_and_loss_factors_of_an_impact_test() {
    let dir = scratch("modal");
    let (csv, rig) = hammer_files(&dir);
    let (_, modes) = impact_test_csv();
    // The truth: 6.14 Hz with loss factor 0.057 and 14.6 Hz with 0.036.
    assert_eq!(modes.len(), 2);
    assert!((modes[0].0 - 6.14).abs() < 0.01 && (modes[1].0 - 14.62).abs() < 0.01);
    // Why these figures should hold: the slowest decay, 1 / (zeta_1 w_1) =
    // 0.92 s, is 11 times shorter than the 10 s between hits, so each
    // record holds the whole transient (no exponential window, no leakage,
    // the added damping zero) and its DFT samples the true spectrum. The
    // records' 0.1 Hz resolution would give the half-power bandwidths,
    // 0.35 and 0.53 Hz, only 3.5 and 5 bins; zero padding to 65536 points
    // interpolates the decayed transient's spectrum to a 0.015 Hz grid,
    // over 20 points a bandwidth. What remains is the half-power method's
    // own bias on an accelerance with two modes (a few %), and the noise
    // over six averages: hence 1 % on frequency, 10 % on loss factor.
    let o = rigscope(&[
        "identify",
        s(&csv),
        "--rig",
        s(&rig),
        "--modal",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["input"], "f_hammer");
    assert_eq!(v["method"], "impact");
    assert_eq!(v["averages"], 6);
    assert!((v["rate_hz"].as_f64().unwrap() - 1000.0).abs() < 1e-6);
    // Above the modes the top mass's accelerance is its mass line, where
    // the short pulse's response competes with ten seconds of noise: the
    // ripple is left out as unresolved peaks, the only warning.
    for w in v["warnings"].as_array().unwrap() {
        assert!(w.as_str().unwrap().contains("left out as noise"), "{w}");
    }
    for channel in ["a_top", "a_bottom"] {
        let found = v["modal"][channel].as_array().unwrap();
        assert_eq!(found.len(), 2, "{channel}: {found:?}");
        for (p, (f_n, eta)) in found.iter().zip(&modes) {
            let f = p["natural_frequency_hz"].as_f64().unwrap();
            let loss = p["loss_factor"].as_f64().unwrap();
            let zeta = p["damping_ratio"].as_f64().unwrap();
            eprintln!(
                "{channel}: f_n {f:.4} Hz (truth {f_n:.4}), loss factor {loss:.4} (truth {eta:.4}), coherence {}",
                p["coherence"]
            );
            assert!((f / f_n - 1.0).abs() < 0.01, "{channel}: {f} vs {f_n}");
            assert!((loss / eta - 1.0).abs() < 0.1, "{channel}: {loss} vs {eta}");
            assert!((zeta - loss / 2.0).abs() < 1e-12);
            assert!(p["coherence"].as_f64().unwrap() > 0.9, "{p}");
            assert!(p["magnitude"].as_f64().unwrap() > 0.0);
        }
    }
    // The table names the channels and the figures.
    let o = rigscope(&["identify", s(&csv), "--rig", s(&rig), "--modal"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    assert!(
        table.contains("a_top (top_acceleration") && table.contains("loss factor"),
        "{table}"
    );
}

/// The impact test (`impact_test_csv`) and its rig, written into `dir`.
fn hammer_files(dir: &Path) -> (PathBuf, PathBuf) {
    let (text, _) = impact_test_csv();
    let csv = dir.join("hammer.csv");
    std::fs::write(&csv, text).unwrap();
    let rig = dir.join("hammer.toml");
    let body = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap() + HAMMER_CHANNELS;
    std::fs::write(&rig, body).unwrap();
    (csv, rig)
}

/// `identify --modal` of an `.mcap` reads only the hammer's group and the
/// chunks of the `--from-s`/`--to-s` slice (not the whole file): the
/// analysis is the one of the same slice of the CSV it was converted from.
#[test]
fn identify_modal_of_an_mcap_slice_matches_the_csv_slice() {
    let dir = scratch("modal-slice");
    let (csv, rig) = hammer_files(&dir);
    let mcap = dir.join("hammer.mcap");
    let o = rigscope(&["convert", s(&csv), "--rig", s(&rig), "--out", s(&mcap)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let modal = |file: &Path| {
        let o = rigscope(&[
            "identify",
            s(file),
            "--rig",
            s(&rig),
            "--modal",
            "--from-s",
            "9.5",
            "--to-s",
            "41",
            "--format",
            "json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str::<serde_json::Value>(&stdout(&o)).unwrap()
    };
    let (from_csv, from_mcap) = (modal(&csv), modal(&mcap));
    assert!(from_mcap["averages"].as_u64().unwrap() >= 2, "{from_mcap}");
    assert_eq!(from_mcap, from_csv);
}

#[test]
fn identify_modal_errors_name_the_channel_and_the_file() {
    let dir = scratch("modal-errors");
    let csv = dir.join("hammer.csv");
    let mut text = String::from("t_s,f_hammer,a_bottom,a_top\n");
    for k in 0..2000 {
        let f = if k % 500 < 5 { 50.0 } else { 0.0 };
        let a = (k as f64 * 0.3).sin() * (-((k % 500) as f64) / 100.0).exp();
        text.push_str(&format!("{},{f},{a},0.25\n", k as f64 / 1000.0));
    }
    std::fs::write(&csv, text).unwrap();
    let rig = dir.join("hammer.toml");
    let body = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap() + HAMMER_CHANNELS;
    std::fs::write(&rig, body).unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["identify", s(&csv), "--rig", s(&rig), "--modal"];
        args.extend_from_slice(extra);
        let o = rigscope(&args);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {}", stdout(&o));
        stderr(&o)
    };
    let err = run(&["--output", "a_top"]);
    assert!(
        err.contains("a_top") && err.contains("flat") && err.contains("hammer.csv"),
        "{err}"
    );
    let err = run(&["--input", "f_hamer"]);
    assert!(
        err.contains("--input f_hamer") && err.contains("f_hammer"),
        "{err}"
    );
    let err = run(&["--output", "a_side"]);
    assert!(
        err.contains("a_side") && err.contains("hammer.csv"),
        "{err}"
    );
    let err = run(&["--to-s", "0.02"]);
    assert!(
        err.contains("too short") && err.contains("hammer.csv"),
        "{err}"
    );
    // By default the flat a_top is left out with a warning, a_bottom read.
    let o = rigscope(&[
        "identify",
        s(&csv),
        "--rig",
        s(&rig),
        "--modal",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(
        v["modal"].get("a_top").is_none() && v["modal"].get("a_bottom").is_some(),
        "{v}"
    );
    assert!(v["warnings"][0].as_str().unwrap().contains("a_top"), "{v}");
    // Without an impact_force (or force) channel, the error says how to name one.
    let plain = dir.join("plain.toml");
    let body = std::fs::read_to_string(&rig)
        .unwrap()
        .replace("quantity = \"impact_force\"", "quantity = \"hammer\"");
    std::fs::write(&plain, body).unwrap();
    let o = rigscope(&["identify", s(&csv), "--rig", s(&plain), "--modal"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("impact_force") && err.contains("--input") && err.contains("hammer.csv"),
        "{err}"
    );
}
