//! `rigscope report` of an impact (hammer) test at the process boundary,
//! on the committed `recordings/hammer.csv` (made by
//! `recordings/make_hammer.py`: the Table 3.1 masses hit on the top mass,
//! modes 6.150 Hz with damping ratio 0.035 and 14.61 Hz with 0.241).

use serde_json::Value;

mod common;
use common::rigscope;

const ARGS: [&str; 4] = [
    "recordings/hammer.csv",
    "--rig",
    "rigs/thesis-2dof-hammer.toml",
    "--format",
];

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn a_hammer_test_reports_an_impact_segment_with_its_modes() {
    let o = rigscope(&[&["report"], &ARGS[..], &["json"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let segs = r["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 1, "{segs:?}");
    let s = &segs[0];
    assert_eq!(s["kind"], "impact");
    // Hits at 1 s and 11 s, the data end at 21 s.
    assert!(
        (f(&s["from_s"]) - 1.0).abs() < 1.0 && f(&s["to_s"]) > 11.0,
        "{s}"
    );
    let i = &s["impact"];
    assert_eq!(
        (&i["input"], &i["frf_over"]),
        (&"f_hammer".into(), &"impact_force".into())
    );
    assert_eq!(i["method"], "impact");
    assert_eq!(f(&i["averages"]), 2.0);
    for ch in ["a_top", "a_bottom"] {
        assert_eq!(i["h1"][ch]["unit"], "m/s^2 per N");
        let mode = &i["modes"][ch][0];
        let fn_hz = f(&mode["natural_frequency_hz"]);
        assert!((fn_hz - 6.150).abs() < 0.01 * 6.150, "{ch}: {fn_hz} Hz");
        assert!(!i["model_frf"][ch].as_array().unwrap().is_empty());
    }
    let model = f(&i["model_modes"][0]["natural_frequency_hz"]);
    assert!((model - 6.150).abs() < 0.01, "model {model} Hz");
    assert!(r["fit"].is_null());
    assert!(r["fit_note"].as_str().unwrap().contains("no base motion"));
    assert!(r["quality"]["f_hammer"].is_object());
}

#[test]
fn the_html_of_a_hammer_test_draws_its_frfs_and_says_why_there_is_no_fit() {
    let dir = std::env::temp_dir().join(format!("rigscope-impact-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("hammer.html");
    let o = rigscope(&[
        "report",
        ARGS[0],
        ARGS[1],
        ARGS[2],
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    for want in [
        "FRF of a_top over the hammer force f_hammer",
        "FRF of a_bottom over the hammer force f_hammer",
        "No base-driven fit",
        "Impact test",
    ] {
        assert!(html.contains(want), "no {want:?}");
    }
    assert!(!html.contains("figure not drawn"));
    assert!(!html.contains("over base displacement"));
}

#[test]
fn fit_of_a_hammer_test_is_refused_saying_why() {
    let o = rigscope(&[&["report"], &ARGS[..], &["json", "--fit", "default"]].concat());
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("impact test") && err.contains("no base-driven fit"),
        "{err}"
    );
    assert!(o.stdout.is_empty());
}
