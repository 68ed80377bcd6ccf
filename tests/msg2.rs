//! Issue 12, "Messages that send users the wrong way": the real binary's
//! wording for the live-fit counts, a demo stopped early, narrow intervals
//! and `identify` with the wrong rig.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rigscope"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn rigscope(args: &[&str]) -> Output {
    bin().args(args).output().expect("run rigscope")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A fresh, empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-msg2-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The numbers in `line`, in order (`1-2` and `3.5` as separate numbers).
fn numbers(line: &str) -> Vec<f64> {
    line.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter_map(|w| w.trim_matches('.').parse().ok())
        .collect()
}

/// Every `[lo, hi]` in `text` has two different ends.
fn assert_interval_ends_differ(text: &str) {
    let mut seen = 0;
    for line in text.lines() {
        let Some((_, rest)) = line.split_once('[') else {
            continue;
        };
        let Some((inside, _)) = rest.split_once(']') else {
            continue;
        };
        let Some((lo, hi)) = inside.split_once(", ") else {
            continue;
        };
        seen += 1;
        assert_ne!(lo.trim(), hi.trim(), "both ends print alike: {line}");
    }
    assert!(seen > 0, "no interval in:\n{text}");
}

#[test]
fn demo_fit_counts_add_up_and_intervals_show_their_width() {
    let dir = scratch("counts");
    let o = rigscope(&[
        "demo",
        "--duration-s",
        "8",
        "--rate-hz",
        "500",
        "--max-speed",
        "--identify-every-s",
        "2",
        "--identify-window-s",
        "4",
        "--viewer",
        "none",
        "--out-dir",
        s(&dir),
    ]);
    let out = text(&o.stdout) + &text(&o.stderr);
    assert!(o.status.success(), "{out}");
    let lines: Vec<&str> = out
        .lines()
        .filter(|l| l.contains("live identification:"))
        .collect();
    assert!(!lines.is_empty(), "{out}");
    for line in lines {
        // "N windows fitted (F from the start values, W warm-started from
        // the previous estimate[, R of them redone in full]): E estimates,
        // X failed"
        assert!(line.contains("windows fitted ("), "{line}");
        assert!(line.contains("from the start values"), "{line}");
        let after = line
            .split_once("live identification:")
            .map_or(line, |(_, r)| r);
        let counts = after.split_once(';').map_or(after, |(a, _)| a);
        let n = numbers(counts);
        let (tried, full, warm) = (n[0], n[1], n[2]);
        let (estimates, failed) = (n[n.len() - 2], n[n.len() - 1]);
        assert!(tried > 0.0, "{line}");
        assert_eq!(full + warm, tried, "{line}");
        assert_eq!(estimates + failed, tried, "{line}");
    }
    let table: String = out
        .lines()
        .skip_while(|l| !l.contains("final window"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_interval_ends_differ(&table);
}

#[test]
fn demo_stopped_early_reports_the_span_it_ran() {
    let dir = scratch("early");
    let child = bin()
        .args([
            "demo",
            "--duration-s",
            "30",
            "--rate-hz",
            "500",
            "--no-identify",
            "--viewer",
            "none",
            "--out-dir",
            s(&dir),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    // SAFETY: sending a signal to our own child process.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let out = text(&o.stdout);
    let line = out
        .lines()
        .find(|l| l.starts_with("harvested energy:"))
        .unwrap_or_else(|| panic!("no energy line:\n{out}\n{}", text(&o.stderr)));
    assert!(line.contains("stopped early, 30 s were asked"), "{line}");
    let span: f64 = line
        .split_once("over the ")
        .and_then(|(_, r)| r.split_once(" s run"))
        .and_then(|(v, _)| v.parse().ok())
        .unwrap_or_else(|| panic!("no span in {line}"));
    assert!(span > 0.5 && span < 15.0, "{span} s in {line}");
}

#[test]
fn identify_with_the_wrong_rig_warns() {
    let o = rigscope(&[
        "identify",
        "recordings/shaker-table-3-1.mcap",
        "--rig",
        "rigs/quarter-car-direct.toml",
    ]);
    let err = text(&o.stderr);
    assert!(
        err.contains("warning: the fit explains little of the data: NRMSE "),
        "{err}\n{}",
        text(&o.stdout)
    );
    assert!(err.contains("(above 0.5;"), "{err}");
    assert!(
        err.contains("differs from the rig stored in recordings/shaker-table-3-1.mcap"),
        "{err}"
    );
    assert!(err.contains("  name: recording \""), "{err}");
}

#[test]
fn identify_with_the_recorded_rig_is_quiet_and_shows_interval_widths() {
    let o = rigscope(&[
        "identify",
        "recordings/shaker-table-3-1.mcap",
        "--rig",
        "rigs/thesis-2dof-halbach.toml",
    ]);
    let (out, err) = (text(&o.stdout), text(&o.stderr));
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("explains little"), "{err}");
    assert!(!err.contains("differs from the rig stored"), "{err}");
    assert_interval_ends_differ(&out);
}
