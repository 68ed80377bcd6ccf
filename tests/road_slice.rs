//! `identify --from-s/--to-s` on a road test (no base motion: the quarter
//! car from its wheel motion, the half car corner by corner) reads only
//! the chunks of the slice. Shown at the process boundary: every chunk
//! after the slice is damaged, so a whole-file read fails on it, and the
//! sliced fit must not notice.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-slice-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run rigscope")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// 120 s of `rig` on a class C road at 1 kHz into `out` (chunks of 1 MiB,
/// about 20 s each), then every chunk that starts 20 s or more after the
/// first one overwritten in its middle (the summary and its chunk index
/// kept). Checks that damage is there: `convert`, which reads the whole
/// file, fails on it.
fn simulate_damaged(rig: &str, out: &Path) {
    let o = run(&[
        "simulate",
        "--rig",
        repo(rig).to_str().unwrap(),
        "--excitation",
        "road:class=C,speed_kmh=40,seed=5",
        "--duration-s",
        "120",
        "--rate-hz",
        "1000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let file = std::fs::File::open(out).unwrap();
    let reader = rigscope::recording::RecordingReader::open(file).unwrap();
    let chunks = &reader.index().chunks;
    let first = chunks.iter().map(|c| c.start).min().unwrap();
    let mut bytes = std::fs::read(out).unwrap();
    let mut damaged = 0;
    for c in chunks.iter().filter(|c| c.start >= first + 20_000_000_000) {
        // Past the chunk's header (opcode, length, times, size, CRC, the
        // compression's name and the records' length): its records.
        let at = c.offset as usize + 80;
        for b in &mut bytes[at..at + 256] {
            *b ^= 0x5a;
        }
        damaged += 1;
    }
    std::fs::write(out, bytes).unwrap();
    assert!(damaged >= 3, "{damaged} of {} chunks damaged", chunks.len());
    let csv = out.with_extension("csv");
    let whole = run(&[
        "convert",
        out.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(!whole.status.success(), "the damage was not seen");
    assert!(
        text(&whole.stderr).contains("chunk"),
        "{}",
        text(&whole.stderr)
    );
}

fn identify(file: &Path, rig: &str, extra: &[&str]) -> Output {
    let rig = repo(rig);
    let mut args = vec![
        "identify",
        file.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "--format",
        "json",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

/// `bl_tm` of a fit's JSON object, within 1 % of the rig's `truth`.
fn assert_bl_near(fit: &serde_json::Value, truth: f64) {
    let bl = fit["parameters"]["bl_tm"]["value"].as_f64().expect("bl_tm");
    assert!(
        (bl / truth - 1.0).abs() < 0.01,
        "bl_tm {bl}, the rig's {truth}"
    );
}

/// `identify --from-s 0 --to-s 10 --format json` of 120 s of `rig`, every
/// chunk after the slice damaged: its JSON.
fn sliced_fit(name: &str, rig: &str) -> serde_json::Value {
    let dir = scratch(name);
    let file = dir.join("run.mcap");
    simulate_damaged(rig, &file);
    let o = identify(&file, rig, &["--from-s", "0", "--to-s", "10"]);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(o.status.success(), "{}", text(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Before, the road path read the whole file (`read_all`) and failed on
/// the first damaged chunk.
#[test]
fn a_sliced_quarter_car_road_fit_reads_only_the_chunks_of_its_slice() {
    let v = sliced_fit("quarter", "rigs/quarter-car-road.toml");
    assert_bl_near(&v, 6.5);
}

/// Each corner's slice from its group's first sample, read by slice.
#[test]
fn a_sliced_half_car_road_fit_reads_only_the_chunks_of_its_slice() {
    let v = sliced_fit("half", "rigs/half-car-road.toml");
    let corners = v["corners"].as_array().expect("corners");
    assert_eq!(corners.len(), 2, "{v}");
    for c in corners {
        assert_bl_near(c, 20.0);
    }
}

#[test]
fn a_sliced_road_fit_past_the_limit_is_refused_with_the_way_out() {
    let dir = scratch("limit");
    let file = dir.join("run.mcap");
    let rig = "rigs/quarter-car-road.toml";
    simulate_damaged(rig, &file);
    // 10 s at 1 kHz is 10000 samples: more than 5000. Refused while
    // reading the slice, before any damaged chunk.
    let o = identify(
        &file,
        rig,
        &["--from-s", "0", "--to-s", "10", "--max-fit-samples", "5000"],
    );
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(err.contains("more than 5000 samples"), "{err}");
    assert!(err.contains("--window-s"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
