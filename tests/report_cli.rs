//! `rigscope report` at the process boundary, on the committed examples
//! (`recordings/stepped-sine.mcap`, `recordings/load-*ohm.mcap`, made by
//! `recordings/make-report-examples.py`): the JSON against the known
//! answers of the Table 3.1 rig they were simulated from, and the HTML's
//! self-containedness.

use rigscope::model::Model;
use rigscope::model::frf::{self, InputPattern};
use rigscope::rig::Rig;
use serde_json::Value;
use std::process::{Command, Output};

const RIG: &str = "recordings/thesis-2dof-lab.toml";
const LOADS: [&str; 3] = [
    "recordings/load-3ohm.mcap",
    "recordings/load-10ohm.mcap",
    "recordings/load-30ohm.mcap",
];
/// The steps as simulated: (Hz, base amplitude m).
const STEPS: [(f64, f64); 8] = [
    (4.0, 0.002),
    (6.5, 0.002),
    (9.0, 0.002),
    (12.0, 0.002),
    (18.0, 0.002),
    (7.0, 0.001),
    (7.0, 0.002),
    (7.0, 0.004),
];

fn rigscope(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

fn json(args: &[&str]) -> Value {
    let o = rigscope(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("JSON")
}

fn rig() -> Rig {
    Rig::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(RIG),
        &[],
    )
    .expect("rig")
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn stepped_sine_report_matches_the_simulated_rig() {
    let r = json(&[
        "report",
        "recordings/stepped-sine.mcap",
        "--rig",
        RIG,
        "--format",
        "json",
    ]);
    let segs = r["segments"].as_array().unwrap();
    assert_eq!(segs.len(), STEPS.len(), "{segs:#?}");
    let ss = Model::from_rig(&rig()).unwrap().ss;
    let out = |q: &str| ss.outputs.iter().position(|o| o.quantity == q).unwrap();
    for (s, (freq, amp)) in segs.iter().zip(STEPS) {
        assert_eq!(s["kind"], "sine", "{s}");
        assert!((f(&s["freq_hz"]) - freq).abs() < 1e-3 * freq, "{s}");
        assert!((f(&s["amplitude_m"]) - amp).abs() < 0.01 * amp, "{s}");
        let h = frf::response(&ss, &InputPattern::Single(0), freq);
        for (ch, q) in [
            ("a_top", "top_acceleration"),
            ("x_rel", "relative_displacement"),
            ("v_load", "voltage"),
        ] {
            let truth = h[out(q)].norm();
            let got = f(&s["frf"][ch]["magnitude"]);
            // The example is simulated at 250 Hz: at 18 Hz (14 samples a
            // cycle) its sampled a_top is 1.7 % off the continuous FRF; the
            // reduction itself holds 1 % (the unit test at 2 kHz).
            let tol = if freq > 15.0 { 0.02 } else { 0.01 };
            assert!(
                (got - truth).abs() < tol * truth,
                "{ch} at {freq} Hz: {got} vs {truth}"
            );
            assert!(f(&s["frf"][ch]["std"]) < 0.01 * truth, "{s}");
            let dphi = (f(&s["frf"][ch]["phase_deg"]) - h[out(q)].arg().to_degrees() + 540.0)
                .rem_euclid(360.0)
                - 180.0;
            assert!(dphi.abs() < 1.0, "{ch} at {freq} Hz: phase off by {dphi}");
        }
        // The harvester is a viscous damper of Re(Bl^2 / (R + Rc + jwL)).
        let w = 2.0 * std::f64::consts::PI * freq;
        let c = 2.8f64.powi(2) * 20.0 / (400.0 + (w * 0.00415).powi(2));
        let c_eq = f(&s["c_eq_ns_per_m"]);
        assert!(
            (c_eq - c).abs() < 0.01 * c,
            "c_eq at {freq} Hz: {c_eq} vs {c}"
        );
        let v = h[out("voltage")].norm() * amp;
        let p = v * v / 2.0 / 10.0;
        // Power goes with V^2: twice the sampled response's deviation.
        let tol = if freq > 15.0 { 0.04 } else { 0.02 };
        assert!((f(&s["mean_power_w"]) - p).abs() < tol * p, "{s}");
        let e = f(&s["efficiency"]);
        assert!(e > 0.0 && e < 1.0, "{s}");
    }
    let laws = r["power_against_amplitude"].as_array().unwrap();
    let at7 = laws
        .iter()
        .find(|l| (f(&l["freq_hz"]) - 7.0).abs() < 0.01)
        .expect("7 Hz power law");
    assert!((f(&at7["law"]["exponent"]) - 2.0).abs() < 0.02, "{at7}");
    for (ch, q) in r["quality"].as_object().unwrap() {
        assert_eq!(
            (f(&q["clipped_s"]), f(&q["gaps"]), f(&q["drops"])),
            (0.0, 0.0, 0.0),
            "{ch}: {q}"
        );
    }
    assert!(r["fit"].is_null());
}

#[test]
fn load_series_report_peaks_at_the_coil_resistance() {
    let mut args = vec!["report"];
    args.extend(LOADS);
    args.extend(["--rig", RIG, "--format", "json"]);
    let r = json(&args);
    let loads: Vec<f64> = r["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| f(&x["load_resistance_ohm"]))
        .collect();
    assert_eq!(loads, vec![3.0, 10.0, 30.0]);
    let curves = r["load_curves"].as_array().unwrap();
    assert_eq!(curves.len(), 1, "{curves:#?}");
    let peak = f(&curves[0]["curve"]["peak_load_ohm"]);
    assert!(
        (peak - 10.0).abs() < 1.0,
        "peak at {peak} ohm: {}",
        curves[0]
    );
    // Every key of the quality map names the file and the channel.
    assert!(
        r["quality"]
            .as_object()
            .unwrap()
            .keys()
            .all(|k| k.starts_with("recordings/load-"))
    );
}

#[test]
fn html_report_is_one_self_contained_page() {
    let dir = std::env::temp_dir().join(format!("rigscope-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("report.html");
    let o = rigscope(&[
        "report",
        "recordings/stepped-sine.mcap",
        "--rig",
        RIG,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.matches("<svg").count() >= 5, "figures missing");
    assert!(!html.contains("<script") && !html.contains("src=") && !html.contains("https:"));
    assert!(!html.contains("figure not drawn"), "a figure failed");
    assert!(html.contains("frequency, Hz") && html.contains("force, N"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_existing_report_is_kept_without_force() {
    let dir = std::env::temp_dir().join(format!("rigscope-report-force-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("report.html");
    std::fs::write(&out, "keep me").unwrap();
    let args = |force: bool| {
        let mut a = vec![
            "report",
            "recordings/stepped-sine.mcap",
            "--rig",
            RIG,
            "--out",
            out.to_str().unwrap(),
        ];
        if force {
            a.push("--force");
        }
        rigscope(&a)
    };
    let o = args(false);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("report.html already exists; pass --force to overwrite it"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me");
    let o = args(true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read_to_string(&out)
            .unwrap()
            .starts_with("<!DOCTYPE html>")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_recording_is_an_error_naming_it() {
    let o = rigscope(&[
        "report",
        "recordings/no-such.mcap",
        "--rig",
        RIG,
        "--format",
        "json",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("recordings/no-such.mcap"));
}

/// Interpolate a (Hz, magnitude) curve at `freq` (log-log, between the
/// two grid points around it).
fn curve_at(curve: &Value, freq: f64) -> f64 {
    let pts: Vec<(f64, f64)> = curve
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (f(&p[0]), f(&p[1])))
        .collect();
    let k = pts.iter().position(|p| p.0 >= freq).expect("grid covers");
    if k == 0 {
        return pts[0].1;
    }
    let ((f0, m0), (f1, m1)) = (pts[k - 1], pts[k]);
    let t = (freq.ln() - f0.ln()) / (f1.ln() - f0.ln());
    (m0.ln() + t * (m1.ln() - m0.ln())).exp()
}

#[test]
fn each_recording_of_a_load_series_has_the_model_of_its_own_load() {
    // Before the fix the FRF figures drew one model (the --rig's 10 ohm)
    // for all three loads: there was no per-recording model at all.
    let mut args = vec!["report"];
    args.extend(LOADS);
    args.extend(["--rig", RIG, "--format", "json"]);
    let r = json(&args);
    let models = &r["recording_model_frf"];
    let mut at_12 = Vec::new();
    for file in LOADS {
        let seg = r["segments"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["recording"] == file)
            .expect("a dwell per recording");
        let measured = f(&seg["frf"]["v_load"]["magnitude"]);
        let model = curve_at(&models[file]["v_load"], f(&seg["freq_hz"]));
        assert!(
            (model - measured).abs() < 0.02 * measured,
            "{file}: model {model} V/m, measured {measured} V/m"
        );
        at_12.push(model);
    }
    // The load voltage grows with the load: three different curves.
    assert!(at_12[0] < at_12[1] && at_12[1] < at_12[2], "{at_12:?}");
}

#[test]
fn html_numbers_carry_their_precision() {
    // Before the fix the recordings table printed the rate as 250.0000.
    let dir = std::env::temp_dir().join(format!("rigscope-report-num-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("report.html");
    let mut args = vec!["report"];
    args.extend(LOADS);
    args.extend(["--rig", RIG, "--out", out.to_str().unwrap()]);
    let o = rigscope(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.contains("<td>250</td>"), "no plain 250 Hz rate");
    assert!(
        html.contains("<td>10</td>") && html.contains("<td>30</td>"),
        "loads"
    );
    assert!(!html.contains(".0000<"), "zero-padded numbers are left");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn random_segment_gives_h1_and_the_fitted_model_with_its_band() {
    // The shipped shaker recording: 30 s of 1-40 Hz random base motion of
    // the Table 3.1 rig (simulated, noise-free model, sensor noise).
    let r = json(&[
        "report",
        "recordings/shaker-table-3-1.mcap",
        "--rig",
        "rigs/thesis-2dof-shaker.toml",
        "--fit",
        "default",
        "--format",
        "json",
    ]);
    let segs = r["segments"].as_array().unwrap();
    let random = segs
        .iter()
        .find(|s| s["kind"] == "random")
        .expect("a random segment");
    let model = &r["recording_model_frf"]["recordings/shaker-table-3-1.mcap"];
    for ch in ["a_top", "v_load"] {
        let c = &random["h1"][ch];
        let freqs = c["freq_hz"].as_array().unwrap();
        let mut checked = 0;
        for (k, fr) in freqs.iter().enumerate() {
            let (fr, coh) = (f(fr), f(&c["coherence"][k]));
            let m = &c["magnitude"][k];
            // Masked exactly where the coherence is low.
            assert_eq!(m.is_null(), coh < f(&c["min_coherence"]), "{ch} at {fr} Hz");
            if m.is_null() || !(3.0..35.0).contains(&fr) {
                continue;
            }
            let truth = curve_at(&model[ch], fr);
            assert!(
                (f(m) - truth).abs() < 0.1 * truth,
                "{ch} at {fr} Hz: H1 {} vs model {truth}",
                f(m)
            );
            checked += 1;
        }
        assert!(checked > 30, "{ch}: {checked} coherent bins in 3-35 Hz");
        // The fitted model's 95 % band: around the fitted curve, and of the
        // order the parameter covariance gives. The rig's own FRF is not
        // inside it everywhere: identify's k1 on this recording is 4 of its
        // std from the truth (9187.8 +- 0.044 N/m against 9188), so the
        // truth is allowed up to 6 band sigmas off, and the band must be
        // narrower than 1 % (the fit is tight on 30 s of clean data).
        let band = r["fitted_frf_band"][ch].as_array().unwrap();
        let fitted = r["fitted_frf"][ch].as_array().unwrap();
        assert!(band.len() > 50, "{ch}: {} band points", band.len());
        // All three curves are on one frequency grid.
        for ((b, m), c) in band.iter().zip(model[ch].as_array().unwrap()).zip(fitted) {
            let (lo, mid, hi) = (f(&b["lo_95"]), f(&b["magnitude"]), f(&b["hi_95"]));
            assert!(lo < mid && mid < hi, "{b}");
            assert_eq!((f(&b["freq_hz"]), mid), (f(&m[0]), f(&c[1])));
            let sigma = (hi.ln() - lo.ln()) / 2.0 / 1.96;
            assert!(sigma < 0.005, "{ch}: {b}");
            let z = (f(&m[1]).ln() - mid.ln()).abs() / sigma;
            assert!(z < 6.0, "{ch}: the rig's FRF {z} band sigmas off: {b}");
        }
    }
}
