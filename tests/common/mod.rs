//! Helpers the process-boundary tests share (each `tests/*.rs` is its own
//! crate and takes what it uses: `mod common;`).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_rigscope");

/// A path in the repository.
pub fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A fresh scratch directory `rigscope-<kind>-<name>-<pid>` under the
/// system's temporary directory.
pub fn scratch(kind: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-{kind}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `rigscope ARGS` run in `dir`.
pub fn run(args: &[&str], dir: &Path) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run rigscope")
}

/// Output bytes as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `rigscope identify FILE --rig RIG --format json EXTRA...` in `dir`:
/// its JSON and its stderr.
pub fn identify_json(
    dir: &Path,
    file: &str,
    rig: &str,
    extra: &[&str],
) -> (serde_json::Value, String) {
    let rig = repo(rig);
    let mut args = vec![
        "identify",
        file,
        "--rig",
        rig.to_str().unwrap(),
        "--format",
        "json",
    ];
    args.extend_from_slice(extra);
    let o = run(&args, dir);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    (serde_json::from_slice(&o.stdout).expect("JSON"), err)
}
