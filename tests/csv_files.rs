//! CSV files through `rigscope convert`: a third-party CSV (SciPy's copy
//! of NASA's GISTEMP global means) with a byte-order mark before its
//! header and `fields = "all"`, compared value for value with Python's csv
//! module (`tests/data/corpus/expected/make_csv_expected.py`); rows that
//! cannot be read are counted and written as ParseError events naming the
//! file and line.

use rigscope::recording::{EventKind, Recording, read_recording};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rigscope(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigscope"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigscope")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rigscope-csv-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn corpus(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/corpus")
        .join(rel)
}

/// The thesis rig with `source` appended.
fn rig(dir: &Path, source: &str) -> PathBuf {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/thesis-2dof-halbach.toml");
    let path = dir.join("rig.toml");
    std::fs::write(&path, std::fs::read_to_string(base).unwrap() + source).unwrap();
    path
}

fn convert(dir: &Path, csv: &Path, rig: &Path) -> (Output, Option<Recording>) {
    let out = dir.join("out.mcap");
    let o = rigscope(&[
        "convert",
        csv.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let rec = std::fs::read(&out)
        .ok()
        .map(|b| read_recording(&b).unwrap());
    (o, rec)
}

fn column(rec: &Recording, c: usize) -> Vec<f64> {
    let n = rec.groups[0].channels.len();
    rec.blocks.iter().flat_map(|b| b.column(c, n)).collect()
}

fn fsum(v: &[f64]) -> f64 {
    // Neumaier: close to Python's exactly rounded math.fsum.
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for &x in v {
        let t = s + x;
        c += if s.abs() >= x.abs() {
            (s - t) + x
        } else {
            (x - t) + s
        };
        s = t;
    }
    s + c
}

#[test]
fn gistemp_with_a_bom_and_fields_all_agrees_with_python_csv() {
    let dir = scratch("gistemp");
    let e: Value = serde_json::from_str(
        &std::fs::read_to_string(corpus("expected/csv/GLB.Ts+dSST.json")).unwrap(),
    )
    .unwrap();
    // The file without its title line (pandas' skiprows=1), a UTF-8 BOM in
    // front as Excel writes it.
    let text = std::fs::read_to_string(corpus("scipy/GLB.Ts+dSST.csv")).unwrap();
    let body = text.split_once('\n').unwrap().1;
    let csv = dir.join("glb.csv");
    std::fs::write(&csv, format!("\u{FEFF}{body}")).unwrap();
    let rig = rig(
        &dir,
        "\n[source]\nkind = \"file\"\npath = \"glb.csv\"\ntime_field = \"Year\"\nfields = \"all\"\n",
    );
    let (o, rec) = convert(&dir, &csv, &rig);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let rec = rec.unwrap();
    let names: Vec<&str> = rec.groups[0]
        .channels
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    let want: Vec<&str> = e["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, want);
    assert!(
        rec.groups[0]
            .channels
            .iter()
            .all(|c| c.quantity == "signal")
    );
    let rows: usize = rec.blocks.iter().map(|b| b.rows()).sum();
    assert_eq!(rows as u64, e["rows"].as_u64().unwrap());
    let t: Vec<i64> = rec
        .blocks
        .iter()
        .flat_map(|b| b.t_source_ns.clone())
        .collect();
    let years = e["time_s"].as_array().unwrap();
    assert_eq!(t[0], years[0].as_f64().unwrap() as i64 * 1_000_000_000);
    assert_eq!(
        *t.last().unwrap(),
        years[1].as_f64().unwrap() as i64 * 1_000_000_000
    );
    for (c, name) in want.iter().enumerate() {
        let col = column(&rec, c);
        let first = e["first"][c].as_f64().unwrap();
        let last = e["last"][c].as_f64().unwrap();
        assert_eq!((col[0], col[col.len() - 1]), (first, last), "{name}");
        let sum = e["sum"][c].as_f64().unwrap();
        assert!((fsum(&col) - sum).abs() <= 1e-12 * rows as f64, "{name}");
    }
    // The rows with `***` are counted, and written as events naming the
    // file and the line.
    let bad: Vec<_> = rec
        .events
        .iter()
        .filter(|e| e.kind == EventKind::ParseError)
        .collect();
    let lines: Vec<String> = e["rejected_lines"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| format!("line {n}:"))
        .collect();
    assert_eq!(bad.len(), lines.len(), "{bad:?}");
    for (ev, line) in bad.iter().zip(&lines) {
        assert!(ev.message.contains("glb.csv"), "{}", ev.message);
        assert!(
            ev.message.contains(line.as_str()),
            "{} ({line})",
            ev.message
        );
        assert!(
            ev.message.contains("not a number for channel(s)"),
            "{}",
            ev.message
        );
    }
}

#[test]
fn rows_with_a_bad_time_are_counted_and_written_as_events() {
    let dir = scratch("badtime");
    let csv = dir.join("run.csv");
    std::fs::write(
        &csv,
        "t_s,v\n0.0,1\n0.001,2\nnoon,3\n0.003,x\n0.004,5,6\n0.005,6\n",
    )
    .unwrap();
    let rig = rig(
        &dir,
        "\n[source]\nkind = \"file\"\npath = \"run.csv\"\ntime_field = \"t_s\"\n\
         \n[[channel]]\nname = \"v\"\nquantity = \"voltage\"\nunit = \"V\"\nfield = \"v\"\n",
    );
    let (o, rec) = convert(&dir, &csv, &rig);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("1 lines with a bad time"), "{err}");
    let rec = rec.unwrap();
    assert_eq!(column(&rec, 0), [1.0, 2.0, 6.0]);
    let bad: Vec<&str> = rec
        .events
        .iter()
        .filter(|e| e.kind == EventKind::ParseError)
        .map(|e| e.message.as_str())
        .collect();
    assert_eq!(bad.len(), 3, "{bad:?}");
    assert!(bad[0].contains("run.csv line 4: the time"), "{}", bad[0]);
    assert!(bad[0].contains("\"noon,3\""), "{}", bad[0]);
    assert!(
        bad[1].contains("line 5: not a number for channel(s) v"),
        "{}",
        bad[1]
    );
    assert!(bad[2].contains("line 6: 3 fields"), "{}", bad[2]);
}
