//! `identify` on a file that is not an MCAP (a CSV, WAV or CAN log) decodes
//! it through its source into a sink that counts the fit's samples as they
//! come: more than `--max-fit-samples` are refused with the way out, as
//! for an `.mcap`, and nothing is fitted.

use std::process::Command;

fn identify(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .arg("identify")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

#[test]
fn a_csv_over_the_sample_limit_is_refused_with_the_way_out() {
    let o = identify(&[
        "recordings/daq.csv",
        "--rig",
        "rigs/thesis-2dof-bench.toml",
        "--max-fit-samples",
        "100",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for needle in [
        "recordings/daq.csv",
        "more than 100 samples of group csv",
        "--window-s",
        "--from-s/--to-s",
        "at 250.0 Hz",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    // A slice under the limit is not refused for its length.
    let o = identify(&[
        "recordings/daq.csv",
        "--rig",
        "rigs/thesis-2dof-bench.toml",
        "--max-fit-samples",
        "100",
        "--from-s",
        "1",
        "--to-s",
        "1.2",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("more than 100 samples"), "{err}");
}
