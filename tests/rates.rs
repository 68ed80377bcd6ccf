//! Sample rates and durations are checked up front, at the process
//! boundary: each out-of-range value from a flag, a rig file or `--set`
//! fails at once with the accepted range, instead of panicking, hanging,
//! exhausting memory or exiting 0 with nothing written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rigscope(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-rates-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const RATE_RANGE: &str = "Hz is outside the accepted 1 to 1000000 Hz (below 1 Hz";
const DURATION_RANGE: &str =
    "s is outside the accepted range: more than 0 and at most 10000000 s (about 116 days";

/// `simulate` with one flag changed; the run is short and valid otherwise.
fn simulate(dir: &Path, flag: &str, value: &str) -> Output {
    let out = dir.join("x.csv");
    let mut args = vec![
        "simulate",
        "--rig",
        "rigs/quarter-car-direct.toml",
        "--excitation",
        "road:class=C,speed_kmh=20,seed=7",
        "--out",
        s(&out),
        "--force",
    ];
    let pair = format!("{flag}={value}");
    for (name, default) in [("--duration-s", "1"), ("--rate-hz", "100")] {
        if name != flag {
            args.extend([name, default]);
        }
    }
    args.push(&pair);
    let _ = std::fs::remove_file(&out);
    let o = rigscope(&args);
    assert_eq!(
        o.status.success(),
        out.exists(),
        "{flag} {value}: {}",
        stderr(&o)
    );
    o
}

/// Fails with exit code 1 (not a panic's 101, not 0) and `expected`.
fn assert_refused(o: &Output, expected: &str, what: &str) {
    assert_eq!(o.status.code(), Some(1), "{what}: {}", stderr(o));
    assert!(stderr(o).contains(expected), "{what}: {}", stderr(o));
}

#[test]
fn simulate_refuses_rates_outside_1_hz_to_1_mhz() {
    let dir = scratch("simulate-rate");
    for (value, shown) in [
        ("1e-300", "1e-300"),
        ("0.001", "0.001"),
        ("1e7", "1e7"),
        ("1e9", "1e9"),
        ("0", "0"),
        ("-5", "-5"),
        ("nan", "NaN"),
        ("inf", "inf"),
    ] {
        let o = simulate(&dir, "--rate-hz", value);
        assert_refused(&o, &format!("--rate-hz = {shown} {RATE_RANGE}"), value);
    }
    // The bounds themselves are accepted.
    let o = simulate(&dir, "--rate-hz", "1");
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn simulate_refuses_durations_outside_0_to_1e7_s() {
    let dir = scratch("simulate-duration");
    for (value, shown) in [
        ("0", "0"),
        ("-1", "-1"),
        ("nan", "NaN"),
        ("inf", "inf"),
        ("1e300", "1e300"),
        ("2e7", "2e7"),
    ] {
        let o = simulate(&dir, "--duration-s", value);
        assert_refused(
            &o,
            &format!("--duration-s = {shown} {DURATION_RANGE}"),
            value,
        );
    }
}

#[test]
fn simulate_refuses_an_oversampled_rate_above_1_mhz() {
    let dir = scratch("simulate-oversample");
    let out = dir.join("x.mcap");
    let o = rigscope(&[
        "simulate",
        "--rig",
        "rigs/quarter-car-direct.toml",
        "--excitation",
        "sine:freq_hz=5,amplitude_m=0.001",
        "--duration-s",
        "1",
        "--rate-hz",
        "500000",
        "--oversample",
        "4",
        "--out",
        s(&out),
    ]);
    assert_refused(
        &o,
        &format!("--rate-hz x --oversample = 2000000 {RATE_RANGE}"),
        "x4",
    );
    assert!(!out.exists());
}

#[test]
fn help_states_the_ranges() {
    let o = rigscope(&["simulate", "--help"]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(text.contains("1 to 1000000 (1 MHz)"), "{text}");
    assert!(text.contains("at most 1e7 (about 116 days)"), "{text}");
}

fn record(dir: &Path, extra: &[&str]) -> Output {
    let out = dir.join("r.mcap");
    let mut args = vec![
        "record",
        "--rig",
        "rigs/quarter-car-direct.toml",
        "--source",
        "sim",
        "--out",
        s(&out),
        "--force",
    ];
    args.extend(extra);
    let o = rigscope(&args);
    assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    o
}

#[test]
fn record_refuses_bad_sim_rates_and_durations() {
    let dir = scratch("record");
    for (value, shown) in [("1e-300", "1e-300"), ("0.001", "0.001"), ("1e7", "1e7")] {
        let o = record(&dir, &["--rate-hz", value, "--duration-s", "1"]);
        assert_refused(&o, &format!("--rate-hz = {shown} {RATE_RANGE}"), value);
    }
    for (value, shown) in [("1e300", "1e300"), ("nan", "NaN"), ("-3", "-3")] {
        let pair = format!("--duration-s={value}");
        let o = record(&dir, &[&pair]);
        assert_refused(
            &o,
            &format!("--duration-s = {shown} {DURATION_RANGE}"),
            value,
        );
    }
}

#[test]
fn rig_file_and_set_rates_are_checked_with_their_origin() {
    let dir = scratch("rig");
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/quarter-car-direct.toml"),
    )
    .unwrap();
    let rig = dir.join("sim.toml");
    let sim = "\n[source]\nkind = \"sim\"\nname = \"sim\"\n\
               excitation = \"sine:freq_hz=5,amplitude_m=0.001\"\nrate_hz = 1e7\n";
    std::fs::write(&rig, format!("{base}{sim}")).unwrap();
    let out = dir.join("r.mcap");
    let o = rigscope(&[
        "record",
        "--rig",
        s(&rig),
        "--duration-s",
        "1",
        "--out",
        s(&out),
    ]);
    let expected = "a sample rate must be between 1 and 1000000 Hz (below 1 Hz";
    assert_refused(&o, expected, "rig file");
    assert!(stderr(&o).contains("sim.toml:"), "{}", stderr(&o));
    // A good file, overridden on the command line.
    std::fs::write(&rig, format!("{base}{}", sim.replace("1e7", "1000"))).unwrap();
    for value in ["0.001", "1e9"] {
        let set = format!("source.rate_hz={value}");
        let o = rigscope(&[
            "record",
            "--rig",
            s(&rig),
            "--set",
            &set,
            "--duration-s",
            "1",
            "--out",
            s(&out),
        ]);
        assert_refused(&o, expected, &set);
        assert!(
            stderr(&o).contains(&format!("--set {set}")),
            "{}",
            stderr(&o)
        );
        assert!(!out.exists());
    }
}
