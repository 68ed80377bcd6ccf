//! The joint fit of a four-poster at the process boundary: `simulate` of
//! `rigs/full-car-four-poster.toml` with every poster on its own random
//! signal (`posters=independent`), at 10 times the recorded rate, with the
//! rig's sensor noise (about 1 % of each output's RMS, the posters exact),
//! then `identify --format json` fits the whole car jointly.

use std::path::Path;

mod common;
use common::{identify_json, repo, run, scratch, text};

const RIG: &str = "rigs/full-car-four-poster.toml";
const SPEC: &str = "random:from_hz=0.5,to_hz=20,rms_m=0.005,seed=2,posters=independent";

fn simulate(dir: &Path, spec: &str, out: &str) {
    let rig = repo(RIG);
    let o = run(
        &[
            "simulate",
            "--rig",
            rig.to_str().unwrap(),
            "--excitation",
            spec,
            "--duration-s",
            "40",
            "--rate-hz",
            "500",
            "--oversample",
            "10",
            "--out",
            out,
        ],
        dir,
    );
    assert!(o.status.success(), "simulate {spec}: {}", text(&o.stderr));
}

/// The rig's values of the joint fit's default keys.
const TRUTH: [(&str, f64); 5] = [
    ("bl_tm", 6.5),
    ("model.front.c2_ns_per_m", 520.0),
    ("model.front.k2_n_per_m", 26000.0),
    ("model.rear.c2_ns_per_m", 520.0),
    ("model.rear.k2_n_per_m", 26000.0),
];

/// Every key within 1 % of the truth, with a finite positive std; the
/// fitted modes (heave, pitch and roll) within 1 % of `truth_modes`.
fn check_joint_fit(v: &serde_json::Value, truth_modes: &serde_json::Value) {
    assert_eq!(v["fit_kind"], "joint", "{v}");
    for (key, truth) in TRUTH {
        let p = &v["parameters"][key];
        let value = p["value"]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} in {v}"));
        assert!((value / truth - 1.0).abs() < 0.01, "{key} = {value}: {v}");
        let std = p["std"].as_f64().unwrap();
        assert!(std > 0.0 && std.is_finite(), "{key} std {std}");
    }
    let names = |m: &serde_json::Value| -> Vec<String> {
        (m.as_array().unwrap().iter())
            .map(|x| x["name"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names(&v["modes"]), ["heave", "pitch", "roll"], "{v}");
    assert_eq!(names(&v["rig_modes"]), ["heave", "pitch", "roll"], "{v}");
    let fitted = v["modes"].as_array().unwrap();
    for (f, r) in fitted.iter().zip(truth_modes.as_array().unwrap()) {
        for key in ["freq_hz", "damping_ratio"] {
            let (a, b) = (f[key].as_f64().unwrap(), r[key].as_f64().unwrap());
            assert!((a / b - 1.0).abs() < 0.01, "{key}: {f} vs {r}");
        }
    }
}

#[test]
fn a_four_poster_recording_with_independent_posters_is_fitted_jointly() {
    let dir = scratch("four-poster", "joint");
    simulate(&dir, SPEC, "four-poster.mcap");
    let (v, err) = identify_json(&dir, "four-poster.mcap", RIG, &[]);
    assert!(
        err.contains("input: base displacement of every wheel"),
        "{err}"
    );
    // The rig's (the truth's) modes: full-car-indirect.toml's 1.43 Hz
    // bounce, 1.88 Hz pitch and 0.84 Hz roll.
    let truth_modes = v["rig_modes"].clone();
    for (m, f) in truth_modes
        .as_array()
        .unwrap()
        .iter()
        .zip([1.43, 1.88, 0.84])
    {
        let got = m["freq_hz"].as_f64().unwrap();
        assert!((got - f).abs() < 0.01, "{m}");
    }
    check_joint_fit(&v, &truth_modes);
    // Started 10-20 % off the truth, it lands there too.
    let off = [
        "--set",
        "harvester.bl_tm=7.5",
        "--set",
        "model.front.c2_ns_per_m=440",
        "--set",
        "model.front.k2_n_per_m=31000",
        "--set",
        "model.rear.c2_ns_per_m=600",
        "--set",
        "model.rear.k2_n_per_m=23000",
    ];
    let (v, _) = identify_json(&dir, "four-poster.mcap", RIG, &off);
    check_joint_fit(&v, &truth_modes);
    // rig_modes are the starting rig's: its pitch is off by more than 1 %.
    let pitch = |m: &serde_json::Value| m[1]["freq_hz"].as_f64().unwrap();
    assert!((pitch(&v["rig_modes"]) / pitch(&truth_modes) - 1.0).abs() > 0.01);
    for (key, start) in [("bl_tm", 7.5), ("model.rear.k2_n_per_m", 23000.0)] {
        assert_eq!(v["parameters"][key]["initial"].as_f64(), Some(start));
    }
}
