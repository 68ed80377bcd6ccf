//! Never silent, at the process boundary: a conversion that decodes no
//! samples, or mostly garbage, exits 1 with the format, the counts and the
//! first bad line, and leaves no output and no `.partial` behind; a run
//! with a few bad lines succeeds and says how many. And rigs for pure
//! logging (no `[model]`, no `[harvester]`): they record, replay, convert
//! and show `info`; `frf`, `simulate` and `identify` say what to add.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test; `RIGSCOPE_BIN` points these tests at another
/// build (e.g. the code before this change, to see them fail there).
fn exe() -> String {
    std::env::var("RIGSCOPE_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_rigscope").to_string())
}

fn rigscope(args: &[&str]) -> Output {
    Command::new(exe())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("run rigscope")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-silent-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A rig with a model and one CSV channel (by index) and one CAN channel
/// (inline, so no DBC is needed).
fn csv_rig(dir: &Path) -> PathBuf {
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string("rigs/thesis-2dof-halbach.toml").unwrap()
        + "\n[[channel]]\nname = \"a_top\"\nquantity = \"top_acceleration\"\nunit = \"m/s^2\"\nfield = 1\n\
           can = { id = 0x100, start_bit = 0, length = 16, byte_order = \"little_endian\" }\n\
           wav_channel = 0\nfull_scale = 1.0\n";
    std::fs::write(&rig, text).unwrap();
    rig
}

/// Converts `input` with the CSV rig; asserts the failure is clean: exit
/// 1, no output, no partial file, no `recover` hint. Returns stderr.
fn failed_conversion(dir: &Path, input: &Path) -> String {
    let rig = csv_rig(dir);
    let out = dir.join("out.mcap");
    let o = rigscope(&["convert", s(input), "--rig", s(&rig), "--out", s(&out)]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("error: "), "{e}");
    assert!(!out.exists(), "a failed conversion left {}", out.display());
    assert!(
        !dir.join(".out.mcap.partial").exists(),
        "a failed conversion left its partial file: {e}"
    );
    assert!(!e.contains("recover"), "no crash, no recover hint: {e}");
    e
}

#[test]
fn an_empty_csv_is_an_error_that_says_so() {
    let dir = scratch("empty-csv");
    let csv = dir.join("daq.csv");
    std::fs::write(&csv, "").unwrap();
    let e = failed_conversion(&dir, &csv);
    assert!(e.contains("no samples decoded"), "{e}");
    assert!(
        e.contains("read as csv from the extension .csv; formats tried: csv"),
        "{e}"
    );
    assert!(
        e.contains("0 lines read, 0 rejected (the input is empty)"),
        "{e}"
    );
}

#[test]
fn a_csv_of_garbage_names_the_first_bad_line() {
    let dir = scratch("garbage-csv");
    let csv = dir.join("daq.csv");
    let mut text = String::from("time,a\n");
    for k in 0..20 {
        text.push_str(&format!("noise{k},\x01junk\n"));
    }
    std::fs::write(&csv, text).unwrap();
    let e = failed_conversion(&dir, &csv);
    assert!(e.contains("most lines could not be read (20 of 20)"), "{e}");
    assert!(e.contains("read as csv from the extension .csv"), "{e}");
    assert!(e.contains("20 lines read, 20 rejected"), "{e}");
    // The excerpt is printable: the control byte is escaped.
    assert!(
        e.contains(
            "first rejected: line 2: \"noise0,\\x01junk\" (the time (field 0) is not a number)"
        ),
        "{e}"
    );
}

#[test]
fn a_candump_log_of_garbage_names_the_first_bad_line() {
    let dir = scratch("garbage-log");
    let log = dir.join("bus.log");
    let mut text = String::new();
    for k in 0..30 {
        text.push_str(&format!("this is not candump {k}\n"));
    }
    std::fs::write(&log, text).unwrap();
    let e = failed_conversion(&dir, &log);
    assert!(e.contains("most lines could not be read (30 of 30)"), "{e}");
    assert!(
        e.contains("read as candump from the extension .log; formats tried: candump"),
        "{e}"
    );
    assert!(e.contains("30 lines read, 30 rejected"), "{e}");
    assert!(
        e.contains("first rejected: line 1: \"this is not candump 0\""),
        "{e}"
    );
}

#[test]
fn a_candump_log_with_no_mapped_frames_is_an_error() {
    let dir = scratch("unmapped-log");
    let log = dir.join("bus.log");
    std::fs::write(&log, "(1.000000) can0 7FF#0102\n(1.001000) can0 7FF#0102\n").unwrap();
    let e = failed_conversion(&dir, &log);
    assert!(e.contains("no samples decoded"), "{e}");
    assert!(e.contains("2 lines read, 0 rejected"), "{e}");
    assert!(e.contains("2 unknown-id frames"), "{e}");
}

#[test]
fn a_wav_with_no_frames_is_an_error() {
    let dir = scratch("empty-wav");
    let wav = dir.join("daq.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 1000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    hound::WavWriter::create(&wav, spec)
        .unwrap()
        .finalize()
        .unwrap();
    let e = failed_conversion(&dir, &wav);
    assert!(e.contains("no samples decoded"), "{e}");
    assert!(e.contains("read as wav from the extension .wav"), "{e}");
    assert!(e.contains("0 frames read"), "{e}");
}

#[test]
fn a_few_bad_lines_pass_with_their_counts() {
    let dir = scratch("few-bad");
    let csv = dir.join("daq.csv");
    let mut text = String::from("t,a\n");
    for k in 0..100 {
        text.push_str(&format!("{}.0,{k}\n", k));
        if k == 49 {
            text.push_str("50.0,oops\n");
        }
    }
    std::fs::write(&csv, text).unwrap();
    let rig = csv_rig(&dir);
    let out = dir.join("out.mcap");
    let o = rigscope(&["convert", s(&csv), "--rig", s(&rig), "--out", s(&out)]);
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert!(out.exists());
    assert!(
        e.contains(
            "source csv: 1 of 101 lines rejected; \
                    the first: line 52: \"50.0,oops\" (not a number for channel(s) a_top)"
        ),
        "{e}"
    );
}

/// A write that fails (the file size limit, as a full disk would) is not a
/// crash: no partial file is left for `recover`, and no hint says so.
#[cfg(unix)]
#[test]
fn a_failed_write_leaves_no_partial_and_no_recover_hint() {
    let dir = scratch("efbig");
    let csv = dir.join("big.csv");
    let mut text = String::from("t,a\n");
    for k in 0..100_000u64 {
        text.push_str(&format!(
            "{}.{:03},{}\n",
            k / 1000,
            k % 1000,
            (k * 7919) % 10007
        ));
    }
    std::fs::write(&csv, text).unwrap();
    let rig = csv_rig(&dir);
    let out = dir.join("out.mcap");
    let script = format!(
        "ulimit -f 16; trap '' XFSZ; exec '{}' convert '{}' --rig '{}' --out '{}'",
        exe(),
        s(&csv),
        s(&rig),
        s(&out)
    );
    let o = Command::new("sh").arg("-c").arg(script).output().unwrap();
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("nothing converted"), "{e}");
    assert!(!e.contains("recover"), "{e}");
    assert!(!out.exists(), "{e}");
    assert!(!dir.join(".out.mcap.partial").exists(), "{e}");
}

#[test]
fn a_missing_input_names_the_file_not_a_set_argument() {
    let dir = scratch("missing");
    let rig = csv_rig(&dir);
    let out = dir.join("out.mcap");
    let missing = dir.join("nope.csv");
    let o = rigscope(&["convert", s(&missing), "--rig", s(&rig), "--out", s(&out)]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("--set"), "{e}");
    assert!(
        e.contains(&format!("cannot open {}", missing.display())),
        "{e}"
    );
    assert!(!out.exists() && !dir.join(".out.mcap.partial").exists());
}

#[test]
fn record_from_a_file_of_garbage_fails_and_says_how_the_format_was_chosen() {
    let dir = scratch("record-garbage");
    let log = dir.join("bus.txt");
    std::fs::write(&log, "garbage\n".repeat(10)).unwrap();
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string("rigs/can-logger.toml")
        .unwrap()
        .replace("../recordings/can-logger.log", s(&log))
        .replace(
            "../recordings/can-logger.dbc",
            &format!("{}/recordings/can-logger.dbc", env!("CARGO_MANIFEST_DIR")),
        );
    std::fs::write(&rig, text).unwrap();
    let out = dir.join("bus.mcap");
    let o = rigscope(&["record", "--rig", s(&rig), "--out", s(&out)]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("most lines could not be read (10 of 10)"), "{e}");
    assert!(e.contains("read as candump from the rig's `format`"), "{e}");
    assert!(e.contains("first rejected: line 1: \"garbage\""), "{e}");
    assert!(!e.contains("recover"), "{e}");
}

// ---- rigs for pure logging ----

const LOGGER: &str = "rigs/can-logger.toml";

#[test]
fn a_logging_rig_records_converts_replays_and_shows_info() {
    let dir = scratch("logger");
    let rec = dir.join("bus.mcap");
    let o = rigscope(&["record", "--rig", LOGGER, "--out", s(&rec)]);
    assert!(o.status.success(), "{}", err(&o));
    let info = rigscope(&["info", s(&rec), "--json"]);
    assert!(info.status.success(), "{}", err(&info));
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let rows: u64 = v["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["rows"].as_u64().unwrap())
        .sum();
    assert!(rows > 0, "{v}");

    let conv = dir.join("conv.mcap");
    let o = rigscope(&[
        "convert",
        "recordings/can-logger.log",
        "--rig",
        LOGGER,
        "--out",
        s(&conv),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(rigscope(&["info", s(&conv)]).status.success());

    let slice = dir.join("slice.mcap");
    let o = rigscope(&["replay", s(&rec), "--max-speed", "--out", s(&slice)]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(slice.exists());
}

#[test]
fn a_logging_rig_shows_traces_without_a_model_and_says_so_once() {
    let dir = scratch("logger-view");
    let rec = dir.join("bus.mcap");
    let rrd = dir.join("bus.rrd");
    let o = rigscope(&[
        "record",
        "--rig",
        LOGGER,
        "--out",
        s(&rec),
        "--viewer",
        &format!("save={}", s(&rrd)),
    ]);
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("has no [model] table").count(), 1, "{e}");
    assert!(
        e.contains("info: rig rigs/can-logger.toml has no [model] table"),
        "{e}"
    );
    assert!(!e.contains("error:"), "{e}");
}

fn no_model(args: &[&str], purpose: &str) {
    let o = rigscope(args);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    let expected = format!(
        "error: rig rigs/can-logger.toml has no [model] table: {purpose} needs the mechanics ([model] with"
    );
    assert!(e.contains(&expected), "{args:?}: {e}");
    assert!(
        e.contains("and a [harvester]") && e.contains("see rigs/thesis-2dof-halbach.toml"),
        "{e}"
    );
}

#[test]
fn frf_simulate_and_identify_say_the_rig_has_no_model() {
    let dir = scratch("logger-model");
    no_model(&["frf", "--rig", LOGGER, "--amplitude-m", "0.002"], "frf");
    let sim = dir.join("sim.csv");
    no_model(
        &[
            "simulate",
            "--rig",
            LOGGER,
            "--excitation",
            "sine:freq_hz=5,amplitude_m=0.001",
            "--duration-s",
            "1",
            "--rate-hz",
            "1000",
            "--out",
            s(&sim),
        ],
        "simulate",
    );
    no_model(
        &[
            "identify",
            "recordings/shaker-table-3-1.mcap",
            "--rig",
            LOGGER,
        ],
        "identify",
    );
    let rec = dir.join("bus.mcap");
    no_model(
        &["record", "--rig", LOGGER, "--out", s(&rec), "--identify"],
        "--identify (the live fit)",
    );
    assert!(!rec.exists());
    no_model(
        &[
            "record",
            "--rig",
            LOGGER,
            "--source",
            "sim",
            "--out",
            s(&rec),
        ],
        "the simulated source `sim`",
    );
}
