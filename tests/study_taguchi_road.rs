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

/// Table 5.1's seven factors, front and rear together.
const TABLE_5_1: [&str; 7] = [
    "k2=model.front.k2_n_per_m,model.rear.k2_n_per_m=15000,30000",
    "c2=model.front.c2_ns_per_m,model.rear.c2_ns_per_m=500,1500",
    "k1=model.front.k1_n_per_m,model.rear.k1_n_per_m=100000,200000",
    "ke=harvester.generator_constant_vs_per_rad=0.01,0.1",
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
        assert_eq!(row.as_slice(), TABLE_5_2[run].as_slice(), "run {}", run + 1);
    }
    let ratio = floats(&v["metrics"]["power_ratio_w_per_m2"]);
    let bandwidth = floats(&v["metrics"]["bandwidth_hz"]);
    // Both tables, for the record: the model's numbers differ from Table
    // 5.3's (the text gives no body mass, pitch inertia or axle distances
    // for its half car, and its power ratio is "dimensionless"), so only
    // the ranking of the factors is compared.
    for run in 0..8 {
        eprintln!(
            "system {}: power ratio {:.4e} W/m^2 (Table 5.3: {:.4e}), bandwidth {:.3} Hz (Table 5.3: {})",
            run + 1,
            ratio[run],
            TABLE_5_3[run].0,
            bandwidth[run],
            TABLE_5_3[run].1
        );
    }
    let power = &v["effects"]["power_ratio_w_per_m2"];
    let ranking: Vec<&str> = power["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_str().unwrap())
        .collect();
    assert_eq!(
        ranking[0], "ke",
        "Table 5.5: the generator constant first; got {ranking:?}"
    );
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

#[test]
fn optimised_system_8_has_a_broader_bandwidth_than_system_8() {
    // System 8 is run 8 of the L8; the optimised System 8 (Table 5.7: c2
    // 2000, c1 120, k_e 0.2) is the shipped half-car-indirect rig.
    let v = half_car_l8(&[]);
    let system_8 = floats(&v["metrics"]["bandwidth_hz"])[7];
    let opt = study(&[
        "sweep",
        "--rig",
        "half-car-indirect",
        "--amplitude-m",
        "0.01",
        "--power",
        "total",
        "--param",
        "harvester.generator_constant_vs_per_rad",
        "--from",
        "0.2",
        "--to",
        "0.2",
        "--points",
        "1",
    ]);
    let optimised = floats(&opt["metrics"]["bandwidth_hz"])[0];
    // The thesis: System 8 5.6 Hz (Table 5.3), the optimised one "nearly
    // doubles" it (Fig 5.8, no number printed).
    eprintln!("bandwidth: System 8 {system_8:.3} Hz, optimised System 8 {optimised:.3} Hz");
    assert!(
        optimised > system_8,
        "optimised {optimised} Hz vs System 8 {system_8} Hz"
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
