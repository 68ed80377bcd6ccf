//! `rigscope study` at the process boundary: each study's JSON against the
//! same quantity `rigscope frf --set` computes, and the design studies of
//! the thesis from the shipped rigs. Where the model disagrees with a
//! printed figure, the test states both numbers and why.

use serde_json::Value;
use std::process::Command;

fn rigscope(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .output()
        .expect("run rigscope");
    assert!(
        out.status.success(),
        "rigscope {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn study(args: &[&str]) -> Value {
    let mut all = vec!["study"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--format", "json"]);
    rigscope(&all)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn column(v: &Value, metric: &str) -> Vec<f64> {
    v["metrics"][metric]
        .as_array()
        .unwrap_or_else(|| panic!("no metric {metric}"))
        .iter()
        .map(f)
        .collect()
}

fn near(value: f64, expected: f64, tolerance: f64) -> bool {
    (value - expected).abs() <= tolerance * expected.abs()
}

/// The resonances `frf --set` finds, as (freq_hz, power_w).
fn frf_resonances(rig: &str, amplitude: &str, set: &[String]) -> Vec<(f64, f64)> {
    let mut args = vec![
        "frf",
        "--rig",
        rig,
        "--amplitude-m",
        amplitude,
        "--format",
        "json",
    ];
    for s in set {
        args.push("--set");
        args.push(s);
    }
    let v = rigscope(&args);
    v["resonances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (f(&r["freq_hz"]), f(&r["power_w"])))
        .collect()
}

#[test]
fn sweep_json_matches_frf_with_set() {
    let v = study(&[
        "sweep",
        "--rig",
        "thesis-2dof-halbach",
        "--amplitude-m",
        "0.002",
        "--param",
        "harvester.bl_tm",
        "--from",
        "2",
        "--to",
        "20",
        "--points",
        "4",
        "--resonance",
        "1",
    ]);
    assert_eq!(v["params"], serde_json::json!(["harvester.bl_tm"]));
    let values = v["values"].as_array().unwrap();
    assert_eq!(values.len(), 4);
    let power = column(&v, "peak_power_w");
    let freq = column(&v, "peak_freq_hz");
    for (i, row) in values.iter().enumerate() {
        let bl = f(&row[0]);
        let res = frf_resonances(
            "thesis-2dof-halbach",
            "0.002",
            &[format!("harvester.bl_tm={bl}")],
        );
        assert!(
            near(power[i], res[0].1, 1e-6),
            "Bl {bl}: {} vs frf {}",
            power[i],
            res[0].1
        );
        assert!(
            near(freq[i], res[0].0, 1e-4),
            "Bl {bl}: {} vs frf {}",
            freq[i],
            res[0].0
        );
        // eq 3.18 with R = R_e = 10 ohm.
        assert!(near(column(&v, "c_e_ns_per_m")[i], bl * bl / 20.0, 1e-12));
    }
    let best = v["best"]["index"].as_u64().unwrap() as usize;
    assert!(power.iter().all(|&p| p <= power[best]));
}

#[test]
fn b_sweep_of_table_3_1_peaks_near_0_79_t_and_3_w() {
    // Fig 3.16: B from 0.0254 T to 1.2954 T at the 110.2 m coil; power at
    // the first mode peaks at 0.7874 T with about 3 W (2 mm base sine, as
    // Fig 3.9's 0.025 W at the original B).
    let v = study(&[
        "sweep",
        "--rig",
        "thesis-2dof-halbach",
        "--amplitude-m",
        "0.002",
        "--coil-length-m",
        "110.2",
        "--param",
        "field_t",
        "--from",
        "0.0254",
        "--to",
        "1.2954",
        "--points",
        "51",
        "--resonance",
        "1",
    ]);
    let best = &v["best"];
    let b = f(&best["params"]["field_t"]);
    let p = f(&best["metrics"]["peak_power_w"]);
    assert!(
        (0.65..=0.95).contains(&b),
        "optimum B {b} T (thesis 0.7874 T)"
    );
    assert!(
        (2.0..=4.5).contains(&p),
        "optimum power {p} W (thesis about 3 W)"
    );
    // The first point is the rig itself.
    assert!(near(column(&v, "peak_power_w")[0], 0.025, 0.1));
}

#[test]
fn ten_times_the_windings_gives_about_ten_times_the_power() {
    // Fig 3.12: 10 x 585 turns, 0.3 W at the first natural frequency,
    // "more than ten times" the 585-turn coil's. Ten times the wire is ten
    // times R_e, and the thesis keeps the load matched (R = R_e): our
    // model gives 0.237 W, x9.4. With the 10 ohm load kept on the 100 ohm
    // coil instead, the power grows only x2.9 (0.0738 W): the coil's own
    // resistance takes the rest.
    let windings = |extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--rig",
            "thesis-2dof-halbach",
            "--amplitude-m",
            "0.002",
            "--param",
            "windings",
            "--from",
            "1",
            "--to",
            "10",
            "--points",
            "2",
            "--resonance",
            "1",
        ];
        args.extend_from_slice(extra);
        study(&args)
    };
    let v = windings(&["--match-load"]);
    let p = column(&v, "peak_power_w");
    let ratio = p[1] / p[0];
    assert!(
        (8.0..=13.0).contains(&ratio),
        "x10 windings: power x{ratio} ({} W vs {} W)",
        p[1],
        p[0]
    );
    assert!(
        near(p[1], 0.3, 0.35),
        "10 x 585 turns: {} W (thesis 0.3 W)",
        p[1]
    );
    // The law is stated in the output.
    assert!(v["laws"][0].as_str().unwrap().contains("L_e x N^2"));
    // The shape does not change: the same first-mode frequency within 1 %.
    let fr = column(&v, "peak_freq_hz");
    assert!(near(fr[1], fr[0], 0.01), "{fr:?}");
    // The load kept at 10 ohm.
    let fixed = column(&windings(&[]), "peak_power_w");
    assert!(
        (2.0..4.0).contains(&(fixed[1] / fixed[0])),
        "fixed load: x{}",
        fixed[1] / fixed[0]
    );
    // frf --set with the law's values gives the same power.
    let res = frf_resonances(
        "thesis-2dof-halbach",
        "0.002",
        &[
            "harvester.bl_tm=28".into(),
            "harvester.coil_resistance_ohm=100".into(),
            "harvester.coil_inductance_h=0.415".into(),
            "harvester.load_resistance_ohm=100".into(),
        ],
    );
    assert!(near(p[1], res[0].1, 1e-6), "{} vs frf {}", p[1], res[0].1);
}

#[test]
fn load_optimum_equals_the_coil_resistance() {
    // Fig 3.11: the most power at the load that matches R_e = 10 ohm.
    let v = study(&[
        "optimize",
        "--rig",
        "thesis-2dof-halbach",
        "--amplitude-m",
        "0.002",
        "--resonance",
        "1",
        "--param",
        "harvester.load_resistance_ohm",
        "--from",
        "1",
        "--to",
        "100",
    ]);
    let r = f(&v["optimum"]["harvester.load_resistance_ohm"]);
    assert!(near(r, 10.0, 0.03), "optimum load {r} ohm, R_e 10 ohm");
    // The optimum's power is what frf --set gives there.
    let res = frf_resonances(
        "thesis-2dof-halbach",
        "0.002",
        &[format!("harvester.load_resistance_ohm={r}")],
    );
    assert!(near(f(&v["metrics"]["peak_power_w"]), res[0].1, 1e-6));
    // At a maximum the first-order sensitivity vanishes.
    let e = f(&v["sensitivity"][0]["elasticity"]);
    assert!(e.abs() < 0.01, "elasticity at the optimum {e}");
}

#[test]
fn damping_constrained_optimum_keeps_c_e() {
    // Fig 3.17-3.18: C_e = (Bl)^2 / (R + R_e) held at 6250 Ns/m. The
    // thesis computes Bl = 250 T m, which is 6250 Ns/m only for
    // R + R_e = 10 ohm; Table 3.1 has 10 + 10 = 20 ohm, so at the same
    // damping Bl = sqrt(6250 * 20) = 353.6 T m when the coil keeps its
    // resistance. Here a longer coil is more wire (R_e grows with l), so
    // the optimum trades B against l as Fig 3.17 does.
    let v = study(&[
        "optimize",
        "--rig",
        "thesis-2dof-halbach",
        "--amplitude-m",
        "0.002",
        "--coil-length-m",
        "110.2",
        "--resonance",
        "1",
        "--param",
        "field_t",
        "--from",
        "0.1",
        "--to",
        "1.5",
        "--param",
        "coil_length_m",
        "--from",
        "10",
        "--to",
        "5000",
        "--constraint",
        "c_e_ns_per_m=6250",
    ]);
    let c_e = f(&v["metrics"]["c_e_ns_per_m"]);
    assert!(near(c_e, 6250.0, 1e-6), "C_e {c_e}");
    let b = f(&v["optimum"]["field_t"]);
    let l = f(&v["optimum"]["coil_length_m"]);
    // The check: (B l)^2 / (10 + 10 l / 110.2) = 6250.
    let expect = (b * l).powi(2) / (10.0 + 10.0 * l / 110.2);
    assert!(near(expect, 6250.0, 1e-6), "B {b} T, l {l} m");
    // And frf --set at that rig gives the same power.
    let bl = b * l;
    let re = 10.0 * l / 110.2;
    let le = 0.00415 * (l / 110.2).powi(2);
    let res = frf_resonances(
        "thesis-2dof-halbach",
        "0.002",
        &[
            format!("harvester.bl_tm={bl}"),
            format!("harvester.coil_resistance_ohm={re}"),
            format!("harvester.coil_inductance_h={le}"),
        ],
    );
    assert!(near(f(&v["metrics"]["peak_power_w"]), res[0].1, 1e-6));
}

#[test]
fn inequality_constraint_holds_at_the_optimum() {
    let v = study(&[
        "optimize",
        "--rig",
        "quarter-car-direct",
        "--amplitude-m",
        "0.01",
        "--param",
        "harvester.bl_tm",
        "--from",
        "1",
        "--to",
        "100",
        "--constraint",
        "bandwidth_hz>=3",
    ]);
    assert!(f(&v["metrics"]["bandwidth_hz"]) >= 3.0);
}

#[test]
fn monte_carlo_of_m1_spreads_the_direct_drive_peak_over_8_to_13_hz() {
    // Fig 4.36(a): 20 % standard deviation of the wheel mass spreads the
    // direct drive's peak power frequency over about 8-13 Hz.
    let v = study(&[
        "montecarlo",
        "--rig",
        "quarter-car-direct",
        "--amplitude-m",
        "0.035",
        "--vary",
        "model.m1_kg=20%",
        "--samples",
        "800",
        "--seed",
        "3",
    ]);
    let pf = &v["metrics"]["peak_freq_hz"];
    let (lo, hi) = (f(&pf["p5"]), f(&pf["p95"]));
    assert!(
        (7.0..=9.5).contains(&lo) && (11.5..=14.0).contains(&hi),
        "5-95 % {lo}-{hi} Hz"
    );
    // m1 lowers the hop frequency: a strong negative rank correlation.
    let rho = f(&v["sensitivity"][0]["peak_freq_hz"]);
    assert!(
        rho < -0.9,
        "rank correlation of m1 with the peak frequency {rho}"
    );
    // The nominal curve is frf's power over the squared amplitude.
    let freqs: Vec<f64> = v["freq_hz"].as_array().unwrap().iter().map(f).collect();
    let nominal: Vec<f64> = v["power_ratio_w_per_m2"]["nominal"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    let frf = rigscope(&[
        "frf",
        "--rig",
        "quarter-car-direct",
        "--amplitude-m",
        "0.035",
        "--format",
        "json",
        "--from-hz",
        &freqs[0].to_string(),
        "--to-hz",
        "30",
        "--points",
        &freqs.len().to_string(),
    ]);
    let power: Vec<f64> = frf["power_w"].as_array().unwrap().iter().map(f).collect();
    for k in [0, freqs.len() / 2, freqs.len() - 1] {
        assert!(
            near(nominal[k], power[k] / (0.035 * 0.035), 1e-9),
            "at {} Hz",
            freqs[k]
        );
    }
    // Bands are ordered.
    let band = |p: &str| -> Vec<f64> {
        v["power_ratio_w_per_m2"][p]
            .as_array()
            .unwrap()
            .iter()
            .map(f)
            .collect()
    };
    let (p5, p50, p95) = (band("p5"), band("p50"), band("p95"));
    assert!((0..p5.len()).all(|k| p5[k] <= p50[k] && p50[k] <= p95[k]));
}

#[test]
fn monte_carlo_is_the_same_on_one_thread_and_two() {
    let args = |threads: &'static str| {
        vec![
            "montecarlo",
            "--rig",
            "quarter-car-direct",
            "--amplitude-m",
            "0.035",
            "--vary",
            "model.k1_n_per_m=20%",
            "--vary",
            "harvester.bl_tm=uniform:5..8",
            "--samples",
            "50",
            "--seed",
            "9",
            "--freq-points",
            "60",
            "--threads",
            threads,
        ]
    };
    assert_eq!(study(&args("1")), study(&args("2")));
}

#[test]
fn unknown_parameter_is_an_error_naming_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args([
            "study",
            "sweep",
            "--rig",
            "thesis-2dof-halbach",
            "--amplitude-m",
            "0.002",
            "--param",
            "harvester.bl",
            "--from",
            "1",
            "--to",
            "2",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("harvester.bl") && err.contains("harvester.bl_tm"),
        "{err}"
    );
}
