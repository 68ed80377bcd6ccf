//! A number that is not finite is an error naming its cause: `frf` on rigs
//! with one value pushed far out of range either prints finite numbers or
//! fails with a message, never a table of NaN with exit 0.

use std::process::{Command, Output};

fn frf(rig: &str, set: &str, format: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args([
            "frf",
            "--rig",
            rig,
            "--amplitude-m",
            "0.002",
            "--points",
            "20",
        ])
        .args(["--format", format, "--set", set])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

#[test]
fn an_overflowing_coupling_is_an_error_naming_the_key() {
    for format in ["table", "json", "csv"] {
        let o = frf(
            "rigs/thesis-2dof-halbach.toml",
            "harvester.bl_tm=1e200",
            format,
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success(),
            "{format}: exit 0 with\n{}",
            String::from_utf8_lossy(&o.stdout)
        );
        assert!(err.contains("not finite"), "{format}: {err}");
        assert!(err.contains("`harvester.bl_tm = 1e200`"), "{format}: {err}");
    }
}

/// Every value of two rigs pushed to 1e200 and 1e-200 in turn: the answer
/// is finite numbers or an error, never NaN or infinity with exit 0.
#[test]
fn extreme_values_give_finite_numbers_or_an_error() {
    let mut refused = 0;
    let mut runs = 0;
    for path in [
        "rigs/thesis-2dof-halbach.toml",
        "rigs/quarter-car-indirect.toml",
    ] {
        let rig = rigscope::rig::Rig::load(std::path::Path::new(path), &[]).expect("rig loads");
        for key in rig.numeric_keys() {
            for value in ["1e200", "1e-200"] {
                let set = format!("{key}={value}");
                let o = frf(path, &set, "csv");
                runs += 1;
                if !o.status.success() {
                    refused += 1;
                    let err = String::from_utf8_lossy(&o.stderr);
                    assert!(err.starts_with("error:"), "{path} {set}: {err}");
                    continue;
                }
                let text = String::from_utf8_lossy(&o.stdout);
                for line in text.lines().skip(1) {
                    for v in line.split(',') {
                        let x: f64 = v.parse().unwrap_or(f64::NAN);
                        assert!(x.is_finite(), "{path} {set}: exit 0 with `{v}` in\n{line}");
                    }
                }
            }
        }
    }
    assert!(runs > 20 && refused > 0, "{runs} runs, {refused} refused");
}
