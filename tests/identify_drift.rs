//! `identify --batch ... --plot` at the process boundary: three simulated
//! half-car road runs, hours apart, each with a temperature channel and
//! its own Bl, fitted corner by corner into a table, and Bl's drift drawn
//! from the table (PNG and SVG); an existing figure is kept without
//! `--force`.

use std::path::{Path, PathBuf};

mod common;
use common::{ok, rigscope};

use rigscope::recording::{
    ChannelGroup, ChannelInfo, RecordingOptions, RecordingWriter, SampleBlock, read_recording,
};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const RIG: &str = "rigs/half-car-road.toml";

/// Run `k`: 20 s on a class C road with Bl `bl`, started `k` x 6 h after
/// the first, with group `thermo` (a coil temperature at 10 Hz, `temp_c`).
fn run(dir: &Path, k: usize, bl: f64, temp_c: f64) -> PathBuf {
    let plain = dir.join(format!("plain-{k}.mcap"));
    ok(&[
        "simulate",
        "--rig",
        RIG,
        "--set",
        &format!("harvester.bl_tm={bl}"),
        "--excitation",
        &format!("road:class=C,speed_kmh=40,seed={k}"),
        "--duration-s",
        "20",
        "--rate-hz",
        "1000",
        "--out",
        s(&plain),
    ]);
    let rec = read_recording(&std::fs::read(&plain).unwrap()).unwrap();
    std::fs::remove_file(&plain).unwrap();
    let mut groups = rec.groups.clone();
    groups.push(ChannelGroup {
        name: "thermo".into(),
        channels: vec![ChannelInfo::new("coil", "temperature", "C")],
    });
    let mut meta = rec.meta.clone();
    meta.start_time_ns += k as i64 * 6 * 3600 * 1_000_000_000;
    let out = dir.join(format!("run-{k}.mcap"));
    let file = std::fs::File::create(&out).unwrap();
    let mut w = RecordingWriter::new(file, &groups, &meta, RecordingOptions::default()).unwrap();
    for b in &rec.blocks {
        w.write_block(b).unwrap();
    }
    let t0 = rec.blocks[0].t_source_ns[0];
    let mut temp = SampleBlock::new(1, 0, 0);
    for i in 0..200 {
        temp.push_row(t0 + i * 100_000_000, &[temp_c]);
    }
    w.write_block(&temp).unwrap();
    w.finish().unwrap();
    out
}

#[test]
fn bl_drift_is_drawn_from_the_batch_table_per_corner() {
    let dir = std::env::temp_dir().join(format!("rigscope-drift-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // Bl falls as the coil warms (magnets lose flux).
    for (k, (bl, t)) in [(20.0, 15.0), (19.4, 35.0), (18.8, 55.0)]
        .iter()
        .enumerate()
    {
        run(&dir, k, *bl, *t);
    }
    let glob = format!("{}/run-*.mcap", dir.display());
    let table = dir.join("fits.csv");
    let png = dir.join("drift.png");
    let batch = |plot: &Path| {
        rigscope(&[
            "identify",
            "--batch",
            &glob,
            "--rig",
            RIG,
            "--out",
            s(&table),
            "--plot",
            s(plot),
        ])
    };
    let o = batch(&png);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("Bl of 6 row(s)") && err.contains("2 series (rig and corner)"),
        "{err}"
    );
    let bytes = std::fs::read(&png).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let info = decoder.read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (1200, 560));
    // An existing figure is kept without --force; the SVG names what it
    // draws, from the same (now resumed) table.
    let o = batch(&png);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("already exists; pass --force"), "{err}");
    let svg = dir.join("drift.svg");
    assert!(batch(&svg).status.success());
    let text = std::fs::read_to_string(&svg).unwrap();
    for label in [
        "half-car-road front",
        "half-car-road rear",
        "against temperature",
        "hours since the first recording",
    ] {
        assert!(text.contains(label), "{label}");
    }
    if std::env::var_os("RIGSCOPE_KEEP_DRIFT").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
