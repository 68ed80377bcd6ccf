//! `rigscope study taguchi` and `study road` at the process boundary: the
//! thesis's Taguchi L8 of the half car (Tables 5.1-5.7) and its road-class
//! power (section 5.4), checked against `frf --set` and `simulate` where
//! they compute the same quantity. Where the model disagrees with a
//! printed number, the test states both and why.

use serde_json::Value;
use std::process::Command;

fn rigscope(args: &[&str]) -> (Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .output()
        .expect("run rigscope");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        out.status.success(),
        "rigscope {}: {stderr}",
        args.join(" ")
    );
    let json = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (json, stderr)
}

fn study(args: &[&str]) -> Value {
    let mut all = vec!["study"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--format", "json"]);
    rigscope(&all).0
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(f)
        .collect()
}

/// Table 5.1's seven factors, front and rear together. The rig holds the
/// generator constant k_e as Bl = k_e / r_g (r_g = 0.01 m, Table 4.3):
/// k_e 0.01 and 0.1 V s/rad are Bl 1 and 10 T m.
const R_G_M: f64 = 0.01;
const TABLE_5_1: [&str; 7] = [
    "k2=model.front.k2_n_per_m,model.rear.k2_n_per_m=15000,30000",
    "c2=model.front.c2_ns_per_m,model.rear.c2_ns_per_m=500,1500",
    "k1=model.front.k1_n_per_m,model.rear.k1_n_per_m=100000,200000",
    "ke=harvester.bl_tm=1,10",
    "c1=model.front.c1_ns_per_m,model.rear.c1_ns_per_m=100,300",
    "R=harvester.coil_resistance_ohm,harvester.load_resistance_ohm=10,200",
    "j=drive.gear_ratio=10,30",
];

/// Table 5.2, the eight test-run systems.
const TABLE_5_2: [[f64; 7]; 8] = [
    [15000.0, 500.0, 100000.0, 0.01, 100.0, 10.0, 10.0],
    [15000.0, 500.0, 100000.0, 0.1, 300.0, 200.0, 30.0],
    [15000.0, 1500.0, 200000.0, 0.01, 100.0, 200.0, 30.0],
    [15000.0, 1500.0, 200000.0, 0.1, 300.0, 10.0, 10.0],
    [30000.0, 500.0, 200000.0, 0.01, 300.0, 10.0, 30.0],
    [30000.0, 500.0, 200000.0, 0.1, 100.0, 200.0, 10.0],
    [30000.0, 1500.0, 100000.0, 0.01, 300.0, 200.0, 10.0],
    [30000.0, 1500.0, 100000.0, 0.1, 100.0, 10.0, 30.0],
];

/// Table 5.3: peak total power ratio (W/m^2) and bandwidth (Hz).
const TABLE_5_3: [(f64, f64); 8] = [
    (12200.0, 1.85),
    (296000.0, 2.35),
    (3247.0, 4.35),
    (527000.0, 5.6),
    (244700.0, 2.25),
    (241000.0, 1.9),
    (67.8, 6.1),
    (970000.0, 5.6),
];

fn half_car_l8(extra: &[&str]) -> Value {
    let mut args = vec![
        "taguchi",
        "--rig",
        "half-car-indirect",
        "--amplitude-m",
        "0.01",
        "--design",
        "L8",
    ];
    for factor in TABLE_5_1 {
        args.extend(["--factor", factor]);
    }
    args.extend_from_slice(extra);
    study(&args)
}

#[test]
fn taguchi_l8_of_the_half_car_is_table_5_2_and_the_generator_constant_leads() {
    let v = half_car_l8(&[]);
    let values: Vec<Vec<f64>> = v["values"].as_array().unwrap().iter().map(floats).collect();
    for (run, row) in values.iter().enumerate() {
        let mut table = TABLE_5_2[run];
        table[3] /= R_G_M;
        for (got, want) in row.iter().zip(table) {
            assert!(
                (got - want).abs() < 1e-9 * want,
                "run {}: {row:?} vs {table:?}",
                run + 1
            );
        }
    }
    let ratio = floats(&v["metrics"]["power_ratio_w_per_m2"]);
    // Table 5.3 is compared run by run in the in-phase test below; here,
    // at the 20 km/h the thesis states, the ranking of the factors.
    let power = &v["effects"]["power_ratio_w_per_m2"];
    let ranking: Vec<&str> = power["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_str().unwrap())
        .collect();
    // Table 5.5: the generator constant first, the coil resistance second.
    assert_eq!(&ranking[..2], &["ke", "R"], "{ranking:?}");
    // Table 5.6: the suspension damping widens the band the most.
    let widest = v["effects"]["bandwidth_hz"]["ranking"][0].as_str();
    assert_eq!(widest, Some("c2"));
    // Table 5.3: System 8 has the highest power ratio, System 7 the lowest.
    assert_eq!(v["best"]["run"], 8);
    let lowest = (0..8).min_by(|&a, &b| ratio[a].total_cmp(&ratio[b]));
    assert_eq!(lowest, Some(6));
    // Table 5.4's arithmetic on the runs: Effect = Average (2) - Average (1).
    let averages: Vec<Vec<f64>> = power["averages"]
        .as_array()
        .unwrap()
        .iter()
        .map(floats)
        .collect();
    let ke_level2: f64 = [1, 3, 5, 7].iter().map(|&i| ratio[i]).sum::<f64>() / 4.0;
    assert!((averages[3][1] - ke_level2).abs() < 1e-9 * ke_level2);
    let effect = floats(&power["effects"])[3];
    assert!((effect - (averages[3][1] - averages[3][0])).abs() < 1e-9 * effect.abs());
}

/// The wheels in phase: at 10^6 km/h the rear wheel's delay (3.2 m / V)
/// is 12 microseconds, under 0.03 rad at 30 Hz.
const IN_PHASE_KMH: &str = "1000000";

#[test]
fn table_5_3_is_the_half_car_with_its_wheels_in_phase() {
    // Table 5.3 is printed for 20 km/h, but its bandwidths are those of
    // the half car with both wheels on the same road at the same time: at
    // 20 km/h the rear wheel's delay (0.58 s) combs the total power curve
    // and cuts every half-power band to 1.4-3.4 Hz. In phase, each run's
    // power ratio and bandwidth come within 30 % of the table (System 8
    // furthest: 7.1e5 vs 9.7e5 W/m^2, 7.0 vs 5.6 Hz).
    let in_phase = half_car_l8(&["--speed-kmh", IN_PHASE_KMH]);
    let at_20 = half_car_l8(&[]);
    let ratio = floats(&in_phase["metrics"]["power_ratio_w_per_m2"]);
    let bandwidth = floats(&in_phase["metrics"]["bandwidth_hz"]);
    let bandwidth_20 = floats(&at_20["metrics"]["bandwidth_hz"]);
    for run in 0..8 {
        let (r, b) = TABLE_5_3[run];
        eprintln!(
            "system {}: power ratio {:.4e} W/m^2 (Table 5.3: {r:.4e}), bandwidth {:.3} Hz \
             (Table 5.3: {b}; at 20 km/h with the delay: {:.3} Hz)",
            run + 1,
            ratio[run],
            bandwidth[run],
            bandwidth_20[run]
        );
        assert!((ratio[run] / r - 1.0).abs() < 0.3, "system {}", run + 1);
        assert!((bandwidth[run] / b - 1.0).abs() < 0.3, "system {}", run + 1);
        assert!(bandwidth_20[run] < 0.8 * b, "system {}", run + 1);
    }
}

#[test]
fn optimised_system_8_has_a_broader_bandwidth_than_system_8() {
    // System 8 is run 8 of the L8; the optimised System 8 (Table 5.7: c2
    // 2000, c1 120, k_e 0.2) is the shipped half-car-indirect rig. The
    // thesis: System 8 5.6 Hz (Table 5.3), the optimised one "nearly
    // doubles" it (Fig 5.8, no number printed), with a higher peak.
    let optimised = |speed: &str| {
        study(&[
            "sweep",
            "--rig",
            "half-car-indirect",
            "--amplitude-m",
            "0.01",
            "--power",
            "total",
            "--speed-kmh",
            speed,
            "--param",
            "harvester.bl_tm",
            "--from",
            "20",
            "--to",
            "20",
            "--points",
            "1",
        ])
    };
    let metric = |v: &Value, m: &str, i: usize| floats(&v["metrics"][m])[i];
    let (s8, opt) = (
        half_car_l8(&["--speed-kmh", IN_PHASE_KMH]),
        optimised(IN_PHASE_KMH),
    );
    let (b8, bo) = (
        metric(&s8, "bandwidth_hz", 7),
        metric(&opt, "bandwidth_hz", 0),
    );
    eprintln!("wheels in phase: bandwidth System 8 {b8:.3} Hz, optimised {bo:.3} Hz");
    assert!(
        bo > 1.2 * b8,
        "in phase: optimised {bo} Hz vs System 8 {b8} Hz"
    );
    // At 20 km/h the delay's comb splits the optimised system's band
    // below System 8's (both stated, not the thesis's claim), while its
    // peak power ratio stays the higher, as Fig 5.8 shows.
    let (s8, opt) = (half_car_l8(&[]), optimised("20"));
    let (b8, bo) = (
        metric(&s8, "bandwidth_hz", 7),
        metric(&opt, "bandwidth_hz", 0),
    );
    eprintln!("20 km/h: bandwidth System 8 {b8:.3} Hz, optimised {bo:.3} Hz");
    let (p8, po) = (
        metric(&s8, "power_ratio_w_per_m2", 7),
        metric(&opt, "power_ratio_w_per_m2", 0),
    );
    assert!(
        po > p8,
        "20 km/h: optimised {po} W/m^2 vs System 8 {p8} W/m^2"
    );
}

#[test]
fn taguchi_runs_match_frf_with_set() {
    let factors = [
        "harvester.bl_tm=2,3.6",
        "model.k2_n_per_m=1500,2100",
        "harvester.load_resistance_ohm=5,20",
    ];
    let mut args = vec![
        "taguchi",
        "--rig",
        "thesis-2dof-halbach",
        "--amplitude-m",
        "0.002",
        "--design",
        "L4",
    ];
    for factor in factors {
        args.extend(["--factor", factor]);
    }
    let v = study(&args);
    let power = floats(&v["metrics"]["peak_power_w"]);
    let values: Vec<Vec<f64>> = v["values"].as_array().unwrap().iter().map(floats).collect();
    assert_eq!(values.len(), 4);
    for (run, row) in values.iter().enumerate() {
        let sets: Vec<String> = factors
            .iter()
            .zip(row)
            .map(|(fac, x)| format!("{}={x}", fac.split('=').next().unwrap()))
            .collect();
        let mut frf = vec![
            "frf",
            "--rig",
            "thesis-2dof-halbach",
            "--amplitude-m",
            "0.002",
        ];
        for s in &sets {
            frf.extend(["--set", s.as_str()]);
        }
        frf.extend(["--format", "json"]);
        let (r, _) = rigscope(&frf);
        let highest = r["resonances"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| f(&x["power_w"]))
            .fold(0.0, f64::max);
        assert!(
            (power[run] - highest).abs() < 1e-4 * highest,
            "run {}: taguchi {} W, frf {highest} W",
            run + 1,
            power[run]
        );
    }
    // L4 confirmation: the best level of each factor by the power ratio.
    let c = &v["confirmation"]["levels"];
    assert_eq!(c.as_array().unwrap().len(), 3);
}

#[test]
fn road_power_rises_four_times_per_class_step() {
    let v = study(&[
        "road",
        "--rig",
        "half-car-indirect",
        "--class",
        "A,B,C",
        "--speed-kmh",
        "20",
        "--duration-s",
        "30",
        "--seeds",
        "2",
        "--rate-hz",
        "200",
    ]);
    let classes = v["classes"].as_array().unwrap();
    let mean = |c: &Value| f(&c["total_mean_power_w"]["mean"]);
    let expected = |c: &Value| f(&c["expected"]["total_mean_power_w"]);
    for k in 0..2 {
        // ISO 8608: G_d(n0) x4 per class; a linear rig: power x4.
        let (a, b) = (&classes[k], &classes[k + 1]);
        let ratio = mean(b) / mean(a);
        assert!((ratio - 4.0).abs() < 0.01, "drives: {ratio}");
        let ratio = expected(b) / expected(a);
        assert!((ratio - 4.0).abs() < 0.01, "expectation: {ratio}");
        // The drives near the expectation over every road.
        assert!(
            (mean(a) / expected(a) - 1.0).abs() < 0.3,
            "{} vs {}",
            mean(a),
            expected(a)
        );
    }
    // Per harvester (front, rear) adds up to the total.
    let c = &classes[2];
    let per: f64 = c["mean_power_w"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| f(&s["mean"]))
        .sum();
    assert!((per - mean(c)).abs() < 1e-9 * mean(c));
    assert_eq!(c["drives"].as_array().unwrap().len(), 2);
}

#[test]
fn road_mean_power_matches_simulate_energy() {
    let dir = std::env::temp_dir().join(format!("rigscope-road-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("drive.csv");
    let (_, stderr) = rigscope(&[
        "simulate",
        "--rig",
        "quarter-car-indirect",
        "--excitation",
        "road:class=C,speed_kmh=20,seed=3",
        "--duration-s",
        "20",
        "--rate-hz",
        "500",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let energy: f64 = stderr
        .split('(')
        .nth(1)
        .and_then(|s| s.split(" J harvested").next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no energy in {stderr}"));
    let v = study(&[
        "road",
        "--rig",
        "quarter-car-indirect",
        "--class",
        "C",
        "--duration-s",
        "20",
        "--seeds",
        "1",
        "--first-seed",
        "3",
        "--settle-s",
        "0",
        "--rate-hz",
        "500",
    ]);
    let c = &v["classes"][0];
    let power = f(&c["total_mean_power_w"]["mean"]);
    // simulate integrates by trapezoids over 0..20 s, the study averages
    // the 10001 samples: the same within the end samples' weight.
    assert!(
        (power * 20.0 - energy).abs() < 2e-3 * energy,
        "study {power} W x 20 s vs simulate {energy} J"
    );
    let per_km = f(&c["energy_per_km_j"]["mean"]);
    assert!((per_km - power * 3600.0 / 20.0).abs() < 1e-9 * per_km);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn road_from_fit_brackets_the_nominal_rig() {
    // A fit of Bl alone with a 5 % standard error (as `identify --format
    // json` prints it): the 95 % interval of the expected power holds the
    // nominal rig's and is about 40 % wide (power ~ Bl^2 near the matched
    // load: 2 x 1.96 x 2 x 5 %).
    let dir = std::env::temp_dir().join(format!("rigscope-fit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fit = dir.join("fit.json");
    let json = r#"{"parameters":{"bl_tm":{"value":2.8,"std":0.14}},"correlation":[[1.0]]}"#;
    std::fs::write(&fit, json).unwrap();
    let v = study(&[
        "road",
        "--rig",
        "thesis-2dof-halbach",
        "--class",
        "C",
        "--speed-kmh",
        "60",
        "--duration-s",
        "20",
        "--seeds",
        "2",
        "--from-fit",
        fit.to_str().unwrap(),
    ]);
    let nominal = f(&v["classes"][0]["expected"]["total_mean_power_w"]);
    let i = &v["fit"][0];
    let (lo, mid, hi) = (f(&i["p2_5_w"]), f(&i["p50_w"]), f(&i["p97_5_w"]));
    assert!(lo < nominal && nominal < hi, "{lo} < {nominal} < {hi}");
    assert!(
        (mid / nominal - 1.0).abs() < 0.03,
        "median {mid} vs nominal {nominal}"
    );
    let width = (hi - lo) / nominal;
    assert!(width > 0.25 && width < 0.55, "relative width {width}");
    std::fs::remove_dir_all(&dir).ok();
}

/// PNG is drawn now (tests/study_plot.rs); JPEG, like every ending but
/// .svg and .png, is still refused before the study runs.
#[test]
fn jpeg_figures_are_refused_before_the_study_runs() {
    let out = Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args([
            "study",
            "road",
            "--rig",
            "half-car-indirect",
            "--plot",
            "road.jpg",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("road.jpg") && err.contains(".svg or .png"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    assert!(!std::path::Path::new("road.jpg").exists());
}
