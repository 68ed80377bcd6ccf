//! The road from the car, at the process boundary: `rigscope simulate` of
//! a car with a `vehicle_speed` channel on an ISO 8608 road (no road
//! channel recorded: the estimator sees the wheel and body accelerations,
//! the speed and the voltage only), then `rigscope identify`, whose `road`
//! must give back the class, a PSD within the class's band, and the
//! design study's energy per km.

use serde_json::Value;
use std::path::{Path, PathBuf};

mod common;
use common::{identify_json, repo, run, scratch, text};

/// quarter-car-road.toml with a vehicle speed channel (km/h, 0.1 km/h of
/// noise), written into `dir`.
fn quarter_car_with_speed(dir: &Path) -> PathBuf {
    let mut rig = std::fs::read_to_string(repo("rigs/quarter-car-road.toml")).unwrap();
    assert!(!rig.contains("base_displacement") && !rig.contains("base_acceleration"));
    rig.push_str(
        "\n[[channel]]\nname = \"speed\"\nquantity = \"vehicle_speed\"\nunit = \"km/h\"\n\
         noise_rms = 0.1\n",
    );
    let path = dir.join("quarter-car-road-speed.toml");
    std::fs::write(&path, rig).unwrap();
    path
}

/// Simulate `rig` for 90 s (1 km at 40 km/h) on `class` into `dir/out`.
fn simulate(dir: &Path, rig: &Path, class: &str, seed: u64, out: &str) {
    let o = run(
        &[
            "simulate",
            "--rig",
            rig.to_str().unwrap(),
            "--excitation",
            &format!("road:class={class},speed_kmh=40,seed={seed}"),
            "--duration-s",
            "90",
            "--rate-hz",
            "1000",
            "--out",
            out,
            "--force",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
}

#[test]
fn the_road_class_is_right_for_classes_b_to_e_at_40_kmh_on_1_km() {
    let dir = scratch("road-class", "classes");
    let rig = quarter_car_with_speed(&dir);
    for (k, class) in ["B", "C", "D", "E"].into_iter().enumerate() {
        let file = format!("{class}.mcap");
        simulate(&dir, &rig, class, 11 + k as u64, &file);
        let (v, _) = identify_json(&dir, &file, rig.to_str().unwrap(), &[]);
        let road = &v["road"];
        let car = &road["car"];
        assert_eq!(car["class"], class, "{road}");
        let distance = car["distance_m"].as_f64().unwrap();
        assert!((distance - 1000.0).abs() < 5.0, "{distance} m");
        let segments = car["segments"].as_array().unwrap();
        assert_eq!(segments.len(), 10, "{road}");
        for s in segments {
            assert_eq!(s["class"], class, "segment {s}");
        }
    }
}

/// The PSD of a class's band edges at `n`: G_d(n0) bounds x (n / n0)^-2.
fn band_edges(class: &str, n: f64) -> (f64, f64) {
    let k = "ABCDEFGH".find(class).unwrap() as i32;
    let centre = 16e-6 * 4f64.powi(k);
    let shape = (n / 0.1).powi(-2);
    (centre / 2.0 * shape, centre * 2.0 * shape)
}

#[test]
fn a_full_car_run_on_class_d_recovers_the_class_and_a_psd_within_its_band() {
    let dir = scratch("road-class", "full");
    let rig = repo("rigs/full-car-road.toml");
    simulate(&dir, &rig, "D", 5, "full.mcap");
    let (v, _) = identify_json(&dir, "full.mcap", rig.to_str().unwrap(), &[]);
    let road = &v["road"];
    let corners = road["corners"].as_array().unwrap();
    assert_eq!(corners.len(), 4, "{road}");
    for c in corners.iter().chain([&road["car"]]) {
        assert_eq!(c["class"], "D", "corner {}", c["corner"]);
        let psd = c["profile_psd"].as_array().unwrap();
        assert!(psd.len() >= 4, "{c}");
        for band in psd {
            let n = band["n_cycles_per_m"].as_f64().unwrap();
            let gd = band["gd_m3"].as_f64().unwrap();
            let (lo, hi) = band_edges("D", n);
            assert!(
                (lo..hi).contains(&gd),
                "corner {}: G_d({n}) = {gd} outside class D's {lo}..{hi}",
                c["corner"]
            );
        }
    }
}

/// `study road` of `rig` on class C at 40 km/h, road seed `seed`, 90 s at
/// 1 kHz: the drive's energy per km and the expectation's, and the
/// drive's comfort.
fn study(dir: &Path, rig: &Path, seed: u64) -> (f64, f64, f64) {
    let o = run(
        &[
            "study",
            "road",
            "--rig",
            rig.to_str().unwrap(),
            "--class",
            "C",
            "--speed-kmh",
            "40",
            "--duration-s",
            "90",
            "--seeds",
            "1",
            "--first-seed",
            &seed.to_string(),
            "--rate-hz",
            "1000",
            "--format",
            "json",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = &v["classes"][0];
    let expected = c["expected"]["total_mean_power_w"].as_f64().unwrap() * 3600.0 / 40.0;
    (
        c["energy_per_km_j"]["mean"].as_f64().unwrap(),
        expected,
        c["comfort_wk_rms_m_per_s2"]["mean"].as_f64().unwrap(),
    )
}

#[test]
fn energy_per_km_agrees_with_the_design_study_for_the_same_rig_and_road() {
    let dir = scratch("road-class", "energy");
    // Full car: the four corners' energy per km summed.
    let rig = repo("rigs/full-car-road.toml");
    simulate(&dir, &rig, "C", 7, "full.mcap");
    let (v, _) = identify_json(&dir, "full.mcap", rig.to_str().unwrap(), &[]);
    let car = v["road"]["car"]["energy_j_per_km"].as_f64().unwrap();
    let (drive, expected, _) = study(&dir, &rig, 7);
    // The same road (seed 7): within 3 % (the study leaves out the first
    // 5 s from rest, the recording's voltage has 1 % noise); the
    // expectation over every class C road: within 10 % (one 1 km drive).
    assert!(
        (car / drive - 1.0).abs() < 0.03,
        "{car} J/km, study {drive}"
    );
    assert!(
        (car / expected - 1.0).abs() < 0.10,
        "{car} J/km, expected {expected}"
    );
    // Quarter car: energy and comfort (the study's body acceleration is
    // the one body accelerometer here).
    let rig = quarter_car_with_speed(&dir);
    simulate(&dir, &rig, "C", 7, "quarter.mcap");
    let (v, _) = identify_json(&dir, "quarter.mcap", rig.to_str().unwrap(), &[]);
    let car = &v["road"]["car"];
    let (drive, _, comfort) = study(&dir, &rig, 7);
    let energy = car["energy_j_per_km"].as_f64().unwrap();
    assert!(
        (energy / drive - 1.0).abs() < 0.03,
        "{energy} J/km, study {drive}"
    );
    let ours = car["comfort_wk_rms_m_per_s2"].as_f64().unwrap();
    assert!(
        (ours / comfort - 1.0).abs() < 0.05,
        "comfort {ours}, study {comfort}"
    );
    let bands = car["power_by_speed"].as_array().unwrap();
    assert_eq!(bands.len(), 1, "{car}");
    assert_eq!(
        (bands[0]["from_kmh"].as_f64(), bands[0]["to_kmh"].as_f64()),
        (Some(35.0), Some(45.0))
    );
}

#[test]
fn without_a_speed_channel_the_road_is_left_out_in_one_line() {
    let dir = scratch("road-class", "nospeed");
    let recording = repo("recordings/road-quarter-car.mcap");
    let (v, stderr) = identify_json(
        &dir,
        recording.to_str().unwrap(),
        "rigs/quarter-car-road.toml",
        &[],
    );
    assert!(v.get("road").is_none(), "{v}");
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("vehicle_speed"))
        .collect();
    assert_eq!(
        lines,
        ["no vehicle_speed channel: the road (ISO 8608 class, energy per km, comfort) is left out"]
    );
}

#[test]
fn a_speed_that_is_not_a_number_is_an_error_naming_the_channel() {
    // A shaker excitation does not travel: the simulated speed channel is
    // NaN, and the road analysis refuses it by name.
    let dir = scratch("road-class", "nan");
    let rig = quarter_car_with_speed(&dir);
    let o = run(
        &[
            "simulate",
            "--rig",
            rig.to_str().unwrap(),
            "--excitation",
            "random:from_hz=0.5,to_hz=30,rms_m=0.005,seed=1",
            "--duration-s",
            "20",
            "--rate-hz",
            "1000",
            "--out",
            "shaker.mcap",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = run(
        &["identify", "shaker.mcap", "--rig", rig.to_str().unwrap()],
        &dir,
    );
    assert!(!o.status.success());
    let stderr = text(&o.stderr);
    assert!(
        stderr.contains("channel speed: sample 0 is NaN (not finite)"),
        "{stderr}"
    );
}

/// `rigscope identify --batch` over `pattern` into `out` (CSV rows as
/// column -> field maps) and its stderr.
fn batch_rows(
    dir: &Path,
    pattern: &str,
    rig: &Path,
    out: &str,
) -> (Vec<std::collections::BTreeMap<String, String>>, String) {
    let args = ["identify", "--batch", pattern, "--rig"];
    let o = run(
        &[&args[..], &[rig.to_str().unwrap(), "--out", out]].concat(),
        dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let csv = std::fs::read_to_string(dir.join(out)).unwrap();
    let mut lines = csv.lines().map(rigscope::identify::batch::csv_split);
    let header = lines.next().unwrap();
    let rows = lines
        .map(|f| header.iter().cloned().zip(f).collect())
        .collect();
    (rows, text(&o.stderr))
}

#[test]
fn a_batch_row_carries_the_road_class_and_speed_where_known() {
    let dir = scratch("road-class", "batch");
    let rig = quarter_car_with_speed(&dir);
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    std::fs::create_dir_all(dir.join("nospeed")).unwrap();
    for seed in [21, 22] {
        let o = run(
            &[
                "simulate",
                "--rig",
                rig.to_str().unwrap(),
                "--excitation",
                &format!("road:class=C,speed_kmh=40,seed={seed}"),
                "--duration-s",
                "30",
                "--rate-hz",
                "1000",
                "--out",
                &format!("runs/c{seed}.mcap"),
            ],
            &dir,
        );
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    let plain = repo("rigs/quarter-car-road.toml");
    let o = run(
        &[
            "simulate",
            "--rig",
            plain.to_str().unwrap(),
            "--excitation",
            "road:class=C,speed_kmh=40,seed=23",
            "--duration-s",
            "30",
            "--rate-hz",
            "1000",
            "--out",
            "nospeed/c23.mcap",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));

    let (rows, _) = batch_rows(&dir, "runs/*.mcap", &rig, "fits.csv");
    assert_eq!(rows.len(), 2, "{rows:?}");
    for row in &rows {
        assert_eq!(row["error"], "", "{row:?}");
        assert_eq!(row["road_class"], "C", "{row:?}");
        let gd: f64 = row["road_gd_n0_m3"].parse().unwrap();
        assert!((64e-6..256e-6).contains(&gd), "G_d(n0) {gd}");
        let speed: f64 = row["speed_mean_kmh"].parse().unwrap();
        assert!((speed / 40.0 - 1.0).abs() < 1e-3, "{speed} km/h");
    }
    // `identify --format json`'s batch row of one file agrees.
    let (v, _) = identify_json(&dir, "runs/c21.mcap", rig.to_str().unwrap(), &[]);
    let one = &v["batch_table"]["rows"][0];
    let row = rows.iter().find(|r| r["file"] == "runs/c21.mcap").unwrap();
    assert_eq!(one["road_class"], "C", "{one}");
    for c in ["road_gd_n0_m3", "speed_mean_kmh"] {
        let batch: f64 = row[c].parse().unwrap();
        assert_eq!(one[c].as_f64(), Some(batch), "{c}: {one}");
    }
    let types = v["batch_table"]["columns"].as_array().unwrap();
    let speed_type = types
        .iter()
        .find(|c| c["name"] == "speed_mean_kmh")
        .unwrap();
    assert_eq!(speed_type["type"], "double");
    // The road columns come last, after every older one.
    let csv = std::fs::read_to_string(dir.join("fits.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with(",error,road_class,road_gd_n0_m3,speed_mean_kmh"),
        "{header}"
    );

    let (rows, _) = batch_rows(&dir, "nospeed/*.mcap", &plain, "nospeed.csv");
    assert_eq!(rows.len(), 1, "{rows:?}");
    let row = &rows[0];
    assert_eq!(row["error"], "", "{row:?}");
    assert!(!row["bl_tm"].is_empty(), "{row:?}");
    for c in ["road_class", "road_gd_n0_m3", "speed_mean_kmh"] {
        assert_eq!(row[c], "", "{c}: {row:?}");
    }

    // A table written before the road columns resumes: its rows are kept
    // (road columns empty) and not refitted.
    let old: String = csv
        .lines()
        .map(|l| {
            let f = rigscope::identify::batch::csv_split(l);
            let n = f.len() - 3;
            let line = f[..n]
                .iter()
                .map(|s| rigscope::format::csv_field(s).into_owned())
                .collect::<Vec<_>>();
            line.join(",") + "\n"
        })
        .collect();
    std::fs::write(dir.join("old.csv"), old).unwrap();
    let (rows, stderr) = batch_rows(&dir, "runs/*.mcap", &rig, "old.csv");
    assert!(stderr.contains("2 already in old.csv"), "{stderr}");
    assert_eq!(rows.len(), 2, "{rows:?}");
    assert!(
        rows.iter()
            .all(|r| r["road_class"].is_empty() && r.len() == header.split(',').count())
    );
}
