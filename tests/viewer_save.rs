//! A saved live view (`--viewer save=FILE.rrd`) through the binary: a
//! max-speed replay holds every sample of every channel on the `time`
//! timeline (read back with rerun's own decoder), in few chunks; an
//! existing `.rrd` is refused without `--force`; the demo's saved view
//! draws no live estimate from a window the sweep had not yet excited.

use rigscope::recording::read_recording;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const RECORDING: &str = "recordings/shaker-table-3-1.mcap";

fn rigscope(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("run rigscope")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "rigscope-viewer-save-{}-{name}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Per entity: (time, value) of every scalar on `time`; and the number of
/// data chunks.
fn read_rrd(path: &Path) -> (BTreeMap<String, Vec<(i64, f64)>>, usize) {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::{Chunk, LogMsg};
    let file = std::fs::File::open(path).expect("open rrd");
    let mut series: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    let mut chunks = 0;
    let scalars = rerun::archetypes::Scalars::descriptor_scalars().component;
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let LogMsg::ArrowMsg(store, arrow) = msg.expect("decode") else {
            continue;
        };
        if store.kind() != rerun::StoreKind::Recording {
            continue;
        }
        chunks += 1;
        let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
        let Some(time) = chunk.timelines().get(&rerun::TimelineName::from("time")) else {
            continue;
        };
        let times = time.times_raw().to_vec();
        let entity = chunk.entity_path().to_string();
        for (row, values) in chunk.iter_slices::<f64>(scalars).enumerate() {
            let s = series.entry(entity.clone()).or_default();
            s.extend(values.iter().map(|&v| (times[row], v)));
        }
    }
    for s in series.values_mut() {
        s.sort_by_key(|p| p.0);
    }
    (series, chunks)
}

#[test]
fn a_max_speed_replay_saved_to_rrd_holds_every_sample_of_every_channel() {
    let dir = scratch("replay");
    let rrd = dir.join("replay.rrd");
    let target = format!("save={}", rrd.display());
    let o = rigscope(&["replay", RECORDING, "--max-speed", "--viewer", &target]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("fell behind"), "{stderr}");
    let rec = read_recording(&std::fs::read(RECORDING).unwrap()).unwrap();
    let (series, chunks) = read_rrd(&rrd);
    let mut checked = 0;
    for (g, group) in rec.groups.iter().enumerate() {
        let n = group.channels.len();
        for (c, ch) in group.channels.iter().enumerate() {
            let expected: Vec<(i64, f64)> = rec
                .blocks
                .iter()
                .filter(|b| usize::from(b.group) == g)
                .flat_map(|b| {
                    b.t_source_ns
                        .iter()
                        .copied()
                        .zip(b.values.chunks(n).map(move |row| row[c]))
                })
                .collect();
            let got = &series[&format!("/signals/{}", ch.name)];
            assert_eq!(got.len(), expected.len(), "{}", ch.name);
            assert!(got == &expected, "{}: samples differ", ch.name);
            checked += expected.len();
        }
    }
    assert!(checked > 100_000, "{checked} samples");
    // The model overlay ran beside it (the recording stores its rig), and
    // everything went out in large chunks.
    assert!(
        series.keys().any(|k| k.starts_with("/model/")),
        "{:?}",
        series.keys()
    );
    assert!(chunks < 500, "{chunks} chunks");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_existing_rrd_is_refused_without_force() {
    let dir = scratch("force");
    let rrd = dir.join("view.rrd");
    std::fs::write(&rrd, b"not a view").unwrap();
    let target = format!("save={}", rrd.display());
    let o = rigscope(&[
        "replay",
        RECORDING,
        "--max-speed",
        "--to-s",
        "1",
        "--viewer",
        &target,
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains(&format!(
            "{} already exists; pass --force to overwrite it",
            rrd.display()
        )),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&rrd).unwrap(), b"not a view");
    let o = rigscope(&[
        "replay",
        RECORDING,
        "--max-speed",
        "--to-s",
        "1",
        "--viewer",
        &target,
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (series, _) = read_rrd(&rrd);
    assert!(!series.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

/// The demo's sweep (1-30 Hz over 30 s) passes the first mode (6.2 Hz)
/// after about 5 s; the fits of its first windows (0-2 s and 0-4 s) are
/// no estimates (bl_tm came out at 25 and 998, truth 2.8) and were drawn
/// as such, setting the panel's scale to 2000. Now each `bl_tm` point in
/// the saved view lies within 50 % of the truth: loose enough that any
/// honest estimate of a window passes (those drawn are within 0.1 %),
/// tight enough that a wild one (a factor of 9 or more here) cannot.
#[test]
fn the_demo_view_draws_no_live_estimate_from_an_unexcited_window() {
    let dir = scratch("demo");
    let rrd = dir.join("demo.rrd");
    let target = format!("save={}", rrd.display());
    let out_dir = dir.join("rec");
    let o = rigscope(&[
        "demo",
        "--max-speed",
        "--viewer",
        &target,
        "--out-dir",
        out_dir.to_str().expect("utf-8 path"),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (series, _) = read_rrd(&rrd);
    let bl = &series["/params/bl_tm/value"];
    assert!(bl.len() >= 10, "{bl:?}");
    for (t, v) in bl {
        assert!(
            (v / 2.8 - 1.0).abs() < 0.5,
            "bl_tm {v} at {} s",
            *t as f64 * 1e-9
        );
    }
    // The held-back fits are counted in the summary, not hidden.
    assert!(
        stdout.contains("estimates held back as unreliable (not drawn)"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
