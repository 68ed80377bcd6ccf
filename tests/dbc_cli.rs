//! End to end: a candump log decoded with a corpus DBC through a rig whose
//! source takes `signals = "all"`, then exported to CSV with and without
//! `--labels` (the DBC's `VAL_` labels in place of the numbers).

use std::path::PathBuf;
use std::process::Command;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/corpus");

fn rigscope(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .output()
        .unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rigscope-dbc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn signals_all_records_labelled_channels_and_convert_writes_labels() {
    let d = dir("labels");
    // choices.dbc: Foo (id 0) has Foo.Foo, signed 8 bits, with VAL_ labels.
    let log = "(1.000000) can0 000#0400000000000000\n\
               (1.001000) can0 000#0000000000000000\n\
               (1.002000) can0 000#FB00000000000000\n";
    std::fs::write(d.join("drive.log"), log).unwrap();
    let rig = format!(
        "name = \"bus\"\n[model]\nlayout = \"quarter-car\"\ndrive = \"direct\"\n\
         m1_kg = 3.99\nm2_kg = 1.59\nk1_n_per_m = 9188.0\nk2_n_per_m = 8666\n\
         c1_ns_per_m = 12.0\nc2_ns_per_m = 50.0\n[harvester]\nbl_tm = 2.8\n\
         coil_resistance_ohm = 10.0\ncoil_inductance_h = 0.00415\nload_resistance_ohm = 10.0\n\
         [[source]]\nkind = \"file\"\npath = \"drive.log\"\ndbc = \"{CORPUS}/cantools/dbc/choices.dbc\"\n\
         signals = \"all\"\n"
    );
    std::fs::write(d.join("bus.toml"), rig).unwrap();
    let s = |p: &str| d.join(p).display().to_string();
    let o = rigscope(&[
        "convert",
        &s("drive.log"),
        "--rig",
        &s("bus.toml"),
        "--out",
        &s("drive.mcap"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = rigscope(&["convert", &s("drive.mcap"), "--out", &s("n.csv")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let numbers = std::fs::read_to_string(d.join("n.csv")).unwrap();
    assert!(numbers.contains("/Foo.Foo,4\n"), "{numbers}");
    let o = rigscope(&[
        "convert",
        &s("drive.mcap"),
        "--out",
        &s("l.csv"),
        "--labels",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let labels = std::fs::read_to_string(d.join("l.csv")).unwrap();
    assert!(labels.contains("Foo.Foo,unused 2\n"), "{labels}");
    assert!(labels.contains("Foo.Foo,With space\n"), "{labels}");
    assert!(labels.contains("Foo.Foo,A negative value\n"), "{labels}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A real car's log (a 2018 Nissan Leaf, `tests/data/corpus/nissan-leaf/`)
/// writes every id with 8 hex digits, so candump syntax makes them
/// extended frames, while its DBC's messages are standard: as cantools
/// does, each frame is decoded by the standard message of its id (and
/// counted), instead of an empty recording. A logger without a model.
#[test]
fn a_real_log_with_8_digit_ids_decodes_with_its_standard_dbc() {
    let d = dir("leaf");
    let rig = format!(
        "name = \"leaf\"\n[[source]]\nkind = \"file\"\npath = \"{CORPUS}/nissan-leaf/demo.log\"\n\
         format = \"candump\"\ndbc = \"{CORPUS}/nissan-leaf/nissan_leaf_2018.dbc\"\nsignals = \"all\"\n"
    );
    std::fs::write(d.join("leaf.toml"), rig).unwrap();
    let s = |p: &str| d.join(p).display().to_string();
    let log = format!("{CORPUS}/nissan-leaf/demo.log");
    let o = rigscope(&[
        "convert",
        &log,
        "--rig",
        &s("leaf.toml"),
        "--out",
        &s("leaf.mcap"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let o = rigscope(&["convert", &s("leaf.mcap"), "--out", &s("leaf.csv")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(d.join("leaf.csv")).unwrap();
    // 412 of the 421 frames are 0x285 (WHEEL_SPEEDS_REAR in the DBC, two
    // or more signals): every one must come out, a value per signal.
    let rows = csv.lines().skip(1).count();
    assert!(rows >= 2 * 412, "{rows} values:\n{err}");
    assert!(
        csv.contains("WHEEL_SPEEDS_REAR.WHEEL_SPEED_RR,"),
        "{csv:.300}"
    );
    let o = rigscope(&["info", &s("leaf.mcap")]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(!info.is_empty());
}
