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

/// `rigscope ARGS` run in the repository.
pub fn rigscope(args: &[&str]) -> Output {
    run(args, Path::new(env!("CARGO_MANIFEST_DIR")))
}

/// `rigscope ARGS` in the repository, which must succeed.
pub fn ok(args: &[&str]) -> Output {
    let o = rigscope(args);
    assert!(
        o.status.success(),
        "rigscope {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Every recording chunk of a saved view (`.rrd`, decoded with rerun's
/// own decoder) with its rows' times on the `time` timeline.
pub fn rrd_chunks(path: &Path) -> Vec<(rerun::log::Chunk, Vec<i64>)> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let file = std::fs::File::open(path).expect("open rrd");
    let mut out = Vec::new();
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let LogMsg::ArrowMsg(store, arrow) = msg.expect("decode") else {
            continue;
        };
        if store.kind() != rerun::StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
        let times: Vec<i64> = (chunk.timelines().get(&rerun::TimelineName::from("time")))
            .map(|t| t.times_raw().to_vec())
            .unwrap_or_default();
        out.push((chunk, times));
    }
    out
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
