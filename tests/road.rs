//! Road tests at the process boundary: `identify` on recordings with no
//! road channel (the suspension stage, per corner on a half car), and
//! `identify --batch` over a directory of small simulated recordings with
//! one broken file, resumed.

use std::path::Path;

mod common;
use common::{identify_json, repo, run, scratch, text};

/// `rigscope simulate` of `rig` on a class C road at 40 km/h into `out`.
fn simulate(rig: &str, seed: u64, duration_s: f64, out: &Path) {
    let o = run(
        &[
            "simulate",
            "--rig",
            repo(rig).to_str().unwrap(),
            "--excitation",
            &format!("road:class=C,speed_kmh=40,seed={seed}"),
            "--duration-s",
            &duration_s.to_string(),
            "--rate-hz",
            "1000",
            "--out",
            out.to_str().unwrap(),
            "--force",
        ],
        out.parent().unwrap(),
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
}

/// The relative error of each stage key in one identify JSON object.
fn stage_errors(fit: &serde_json::Value, truth: &[(&str, f64)]) -> Vec<(String, f64)> {
    truth
        .iter()
        .map(|(k, t)| {
            let v = fit["parameters"][k]["value"]
                .as_f64()
                .unwrap_or_else(|| panic!("{k} in {fit}"));
            (k.to_string(), (v / t - 1.0).abs())
        })
        .collect()
}

#[test]
fn a_quarter_car_road_test_fits_the_suspension_stage_and_says_so() {
    let dir = scratch("road", "quarter");
    let file = dir.join("run.mcap");
    simulate("rigs/quarter-car-road.toml", 3, 20.0, &file);
    let (v, err) = identify_json(&dir, "run.mcap", "rigs/quarter-car-road.toml", &[]);
    assert!(
        err.contains("input: bottom_acceleration `a_wheel`"),
        "{err}"
    );
    let truth = [
        ("bl_tm", 6.5),
        ("c2_ns_per_m", 520.0),
        ("k2_n_per_m", 26000.0),
    ];
    for (k, e) in stage_errors(&v, &truth) {
        assert!(e < 0.01, "{k} off by {e}: {v}");
    }
    let warnings = v["warnings"].to_string();
    assert!(warnings.contains("model.k1_n_per_m"), "{warnings}");
    // m2_kg with --fit, when the corner load is unknown.
    let fit = ["--fit", "bl_tm,c2_ns_per_m,k2_n_per_m,m2_kg"];
    let (v, _) = identify_json(&dir, "run.mcap", "rigs/quarter-car-road.toml", &fit);
    let m2 = v["parameters"]["model.m2_kg"]["value"].as_f64().unwrap();
    assert!((m2 / 260.0 - 1.0).abs() < 0.01, "m2 {m2}");
}

#[test]
fn a_half_car_road_test_fits_each_corner_from_its_own_channels() {
    let dir = scratch("road", "half");
    let file = dir.join("half.mcap");
    simulate("rigs/half-car-road.toml", 4, 20.0, &file);
    let (v, _) = identify_json(&dir, "half.mcap", "rigs/half-car-road.toml", &[]);
    let corners = v["corners"].as_array().expect("a corners array");
    assert_eq!(corners.len(), 2, "{v}");
    let truth = [
        ("bl_tm", 20.0),
        ("c2_ns_per_m", 2000.0),
        ("k2_n_per_m", 30000.0),
    ];
    for (c, name) in corners.iter().zip(["front", "rear"]) {
        assert_eq!(c["corner"], name);
        assert_eq!(c["input"], format!("a_wheel_{name}"));
        for (k, e) in stage_errors(c, &truth) {
            assert!(e < 0.01, "{name} {k} off by {e}");
        }
        let nrmse = c["fit"]["nrmse"].as_object().unwrap();
        assert!(nrmse.keys().all(|k| k.ends_with(name)), "{nrmse:?}");
    }
}

fn rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn a_batch_skips_a_broken_file_fails_and_resumes_by_content() {
    let dir = scratch("road", "batch");
    std::fs::create_dir_all(dir.join("runs/day1")).unwrap();
    std::fs::create_dir_all(dir.join("runs/day2")).unwrap();
    for (seed, name) in [
        (1, "runs/day1/a.mcap"),
        (2, "runs/day1/b.mcap"),
        (3, "runs/day2/c.mcap"),
    ] {
        simulate("rigs/quarter-car-road.toml", seed, 10.0, &dir.join(name));
    }
    let good = std::fs::read(dir.join("runs/day1/a.mcap")).unwrap();
    std::fs::write(dir.join("runs/day2/broken.mcap"), &good[..good.len() / 3]).unwrap();
    std::fs::write(dir.join("runs/notes.txt"), "not a recording").unwrap();
    let rig = repo("rigs/quarter-car-road.toml");
    let batch = |out: &str| {
        run(
            &[
                "identify",
                "--batch",
                "runs/**/*.mcap",
                "--rig",
                rig.to_str().unwrap(),
                "--out",
                out,
            ],
            &dir,
        )
    };
    let o = batch("fits.csv");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("runs/day2/broken.mcap: FAILED"), "{err}");
    let table = rows(&dir.join("fits.csv"));
    let header = &table[0];
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(table.len(), 5, "header and four rows: {table:?}");
    let mut files: Vec<&str> = table[1..].iter().map(|r| r[col("file")].as_str()).collect();
    files.sort();
    assert_eq!(
        files,
        [
            "runs/day1/a.mcap",
            "runs/day1/b.mcap",
            "runs/day2/broken.mcap",
            "runs/day2/c.mcap"
        ]
    );
    for r in &table[1..] {
        let broken = r[col("file")].ends_with("broken.mcap");
        assert_eq!(r[col("error")].is_empty(), !broken, "{r:?}");
        if !broken {
            let k2: f64 = r[col("k2_n_per_m")].parse().unwrap();
            let lo: f64 = r[col("k2_n_per_m_ci95_low")].parse().unwrap();
            let hi: f64 = r[col("k2_n_per_m_ci95_high")].parse().unwrap();
            assert!(
                (k2 / 26000.0 - 1.0).abs() < 0.01 && lo < k2 && k2 < hi,
                "{r:?}"
            );
            assert!(!r[col("nrmse_voltage")].is_empty() && r[col("nrmse_force")].is_empty());
            assert_eq!(r[col("rig")], "quarter-car-road");
            assert!(r[col("start_time")].starts_with("20"), "{r:?}");
        }
    }
    // Resumed: nothing refitted, and the broken file still fails the run.
    let o = batch("fits.csv");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("0 fitted (0 rows), 4 already in fits.csv"),
        "{err}"
    );
    assert_eq!(rows(&dir.join("fits.csv")).len(), 5);
    // A changed file is refitted, the others are not.
    std::fs::remove_file(dir.join("runs/day2/broken.mcap")).unwrap();
    simulate(
        "rigs/quarter-car-road.toml",
        9,
        10.0,
        &dir.join("runs/day1/b.mcap"),
    );
    let o = batch("fits.csv");
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("1 fitted (1 rows), 2 already in fits.csv, 0 failed"),
        "{err}"
    );
    assert_eq!(rows(&dir.join("fits.csv")).len(), 6);
    // JSON lines, one object per row, and a pattern that matches nothing.
    let o = batch("fits.jsonl");
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lines = std::fs::read_to_string(dir.join("fits.jsonl")).unwrap();
    let objects: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(objects.len(), 3);
    assert!(
        objects
            .iter()
            .all(|o| o["bl_tm"].as_f64().is_some() && o["error"].is_null())
    );
    let o = run(
        &[
            "identify",
            "--batch",
            "nothing/*.mcap",
            "--rig",
            rig.to_str().unwrap(),
            "--out",
            "x.csv",
        ],
        &dir,
    );
    assert!(!o.status.success());
}

/// A Parquet table read with the parquet crate: its columns with their
/// Arrow types, and each row's values as the CSV would print them (None
/// for a null).
/// A table's (column, Arrow type) pairs and its rows' printed values.
#[cfg(feature = "parquet")]
type Printed = (Vec<(String, String)>, Vec<Vec<Option<String>>>);

#[cfg(feature = "parquet")]
fn parquet_table(path: &Path) -> Printed {
    use arrow_array::{Array, BooleanArray, Float64Array, Int64Array, StringArray};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let file = std::fs::File::open(path).unwrap();
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    let schema: Vec<(String, String)> = builder
        .schema()
        .fields()
        .iter()
        .map(|f| (f.name().clone(), f.data_type().to_string()))
        .collect();
    let mut rows = Vec::new();
    for batch in builder.build().unwrap() {
        let batch = batch.unwrap();
        for k in 0..batch.num_rows() {
            let row = batch.columns().iter().map(|a| {
                let any = a.as_any();
                (!a.is_null(k)).then(|| {
                    if let Some(a) = any.downcast_ref::<StringArray>() {
                        a.value(k).to_string()
                    } else if let Some(a) = any.downcast_ref::<Float64Array>() {
                        // As serde_json prints an f64 (the CSV's numbers).
                        serde_json::json!(a.value(k)).to_string()
                    } else if let Some(a) = any.downcast_ref::<Int64Array>() {
                        a.value(k).to_string()
                    } else {
                        let a = any.downcast_ref::<BooleanArray>().expect("a known type");
                        a.value(k).to_string()
                    }
                })
            });
            rows.push(row.collect());
        }
    }
    (schema, rows)
}

#[cfg(feature = "parquet")]
#[test]
fn a_parquet_batch_holds_the_csv_s_rows_typed_and_resumes_from_itself() {
    let dir = scratch("road", "parquet");
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    for seed in [5, 6] {
        simulate(
            "rigs/quarter-car-road.toml",
            seed,
            8.0,
            &dir.join(format!("runs/car-{seed}.mcap")),
        );
    }
    let good = std::fs::read(dir.join("runs/car-5.mcap")).unwrap();
    std::fs::write(dir.join("runs/cut, short.mcap"), &good[..good.len() / 3]).unwrap();
    let rig = repo("rigs/quarter-car-road.toml");
    let batch = |out: &str| {
        let args = ["identify", "--batch", "runs/*.mcap", "--rig"];
        let rest = ["--out", out, "--jobs", "1"];
        let mut all: Vec<&str> = args.to_vec();
        all.push(rig.to_str().unwrap());
        all.extend(rest);
        run(&all, &dir)
    };
    for out in ["fits.csv", "fits.parquet"] {
        let o = batch(out);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    }
    let csv = std::fs::read_to_string(dir.join("fits.csv")).unwrap();
    let mut lines = csv.lines().map(rigscope::identify::batch::csv_split);
    let header = lines.next().unwrap();
    let csv_rows: Vec<Vec<String>> = lines.collect();
    let (schema, rows) = parquet_table(&dir.join("fits.parquet"));
    let names: Vec<&String> = schema.iter().map(|(n, _)| n).collect();
    assert_eq!(names, header.iter().collect::<Vec<_>>());
    let type_of = |c: &str| schema.iter().find(|(n, _)| n == c).unwrap().1.as_str();
    assert_eq!(type_of("file"), "Utf8");
    assert_eq!(type_of("samples"), "Int64");
    assert_eq!(type_of("harvester"), "Int64");
    assert_eq!(type_of("bl_tm_ci95_high"), "Float64");
    assert_eq!(type_of("converged"), "Boolean");
    assert_eq!(rows.len(), 3);
    // Value for value (both in file order with --jobs 1): the CSV's empty
    // field is a null, or an empty string in a text column.
    for (p, c) in rows.iter().zip(&csv_rows) {
        for ((v, f), (name, _)) in p.iter().zip(c).zip(&schema) {
            let shown = v.clone().unwrap_or_default();
            assert_eq!(&shown, f, "column {name} of {c:?}");
        }
    }
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let broken = rows
        .iter()
        .find(|r| r[0].as_deref() == Some("runs/cut, short.mcap"));
    assert!(broken.unwrap()[col("error")].is_some(), "{rows:?}");
    assert!(rows.iter().filter(|r| r[col("error")].is_none()).count() == 2);
    // Resumed from the Parquet table: nothing refitted, still failing.
    let o = batch("fits.parquet");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("0 fitted (0 rows), 3 already in fits.parquet"),
        "{err}"
    );
    assert_eq!(parquet_table(&dir.join("fits.parquet")).1, rows);
    // A stopped batch leaves its rows in the journal: the next run keeps
    // them, refits nothing, and writes them into the table.
    std::fs::remove_file(dir.join("fits.parquet")).unwrap();
    std::fs::write(dir.join(".fits.parquet.partial.csv"), &csv).unwrap();
    let o = batch("fits.parquet");
    let err = text(&o.stderr);
    assert!(err.contains("3 row(s) of a stopped batch, kept"), "{err}");
    assert!(
        err.contains("0 fitted (0 rows), 3 already in fits.parquet"),
        "{err}"
    );
    assert_eq!(parquet_table(&dir.join("fits.parquet")).1, rows);
    assert!(!dir.join(".fits.parquet.partial.csv").exists());
    // A file that is not Parquet is refused, and left alone.
    std::fs::write(dir.join("other.parquet"), "not parquet").unwrap();
    let o = batch("other.parquet");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("other.parquet"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("other.parquet")).unwrap(),
        "not parquet"
    );
}

#[test]
fn a_single_file_identify_json_carries_the_batch_row_of_that_file() {
    let dir = scratch("road", "batch-row");
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    simulate(
        "rigs/quarter-car-road.toml",
        8,
        8.0,
        &dir.join("runs/a.mcap"),
    );
    let rig = repo("rigs/quarter-car-road.toml");
    let rig = rig.to_str().unwrap();
    let args = [
        "identify",
        "--batch",
        "runs/*.mcap",
        "--rig",
        rig,
        "--out",
        "f.jsonl",
    ];
    let o = run(&args, &dir);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let line = std::fs::read_to_string(dir.join("f.jsonl")).unwrap();
    let batch_row: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    let (v, _) = identify_json(&dir, "runs/a.mcap", "rigs/quarter-car-road.toml", &[]);
    let table = &v["batch_table"];
    let rows = table["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 1, "{table}");
    assert_eq!(rows[0], batch_row);
    let columns = table["columns"].as_array().unwrap();
    assert_eq!(columns.len(), batch_row.as_object().unwrap().len());
    assert_eq!(
        columns[0],
        serde_json::json!({"name": "file", "type": "string"})
    );
    let samples = columns.iter().find(|c| c["name"] == "samples").unwrap();
    assert_eq!(samples["type"], "long");
}

// `identify --batch --window-s`: each recording is streamed window by
// window (the single-file `--window-s` loop), so a damaged chunk late in a
// file costs only the windows from it on; each window's row is the single
// fit of that slice; and the single-file `--window-s --cold-starts
// --format json` carries the same rows as its `batch_table` (what
// `examples/spark_identify.py` maps).

const RIG: &str = "rigs/quarter-car-road.toml";

/// 120 s of the road rig at 1 kHz (six chunks of 1 MiB) in `runs/a.mcap`,
/// one byte flipped 70 % into it (a chunk of about 60-80 s).
fn damaged(dir: &Path) {
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    let path = dir.join("runs/a.mcap");
    simulate(RIG, 4, 120.0, &path);
    let mut bytes = std::fs::read(&path).unwrap();
    let at = bytes.len() * 7 / 10;
    bytes[at] ^= 0xff;
    std::fs::write(&path, bytes).unwrap();
}

fn jsonl(path: &Path) -> Vec<serde_json::Value> {
    (std::fs::read_to_string(path).unwrap().lines())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_damaged_chunk_costs_a_windowed_batch_only_the_windows_from_it_on() {
    let dir = scratch("road", "batch-windows");
    damaged(&dir);
    let rig = repo(RIG);
    let rig = rig.to_str().unwrap();
    let batch = ["identify", "--batch", "runs/*.mcap", "--rig", rig];
    let o = run(
        &[&batch[..], &["--window-s", "10", "--out", "f.jsonl"]].concat(),
        &dir,
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let rows = jsonl(&dir.join("f.jsonl"));
    let (good, bad): (Vec<_>, Vec<_>) = rows.iter().partition(|r| r["error"].is_null());
    // Read whole, the file was one error row: the windows before the
    // damaged chunk are fitted now, each 10 s of it, in order.
    assert!(good.len() >= 4, "{err}\n{rows:?}");
    for (k, r) in good.iter().enumerate() {
        assert_eq!(r["from_s"], serde_json::json!(10.0 * k as f64), "{r}");
        assert_eq!(r["samples"], 10_000, "{r}");
        let k2 = r["k2_n_per_m"].as_f64().unwrap();
        assert!((k2 / 26000.0 - 1.0).abs() < 0.01, "{r}");
    }
    assert_eq!(bad.len(), 1, "{rows:?}");
    let why = bad[0]["error"].as_str().unwrap();
    assert!(why.contains("bad chunk CRC"), "{why}");
    assert!(
        why.contains(&format!("windows from {} s on", 10 * good.len())),
        "{why}"
    );
    assert!(err.contains("failed"), "{err}");
    // A window's row is the single fit of its slice (every window fitted
    // cold, as before windows were streamed).
    let o = run(
        &[
            "identify",
            "runs/a.mcap",
            "--rig",
            rig,
            "--from-s",
            "10",
            "--to-s",
            "20",
            "--format",
            "json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let single: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(single["batch_table"]["rows"][0], *good[1]);
    // The single-file windowed JSON: the same rows, the error row too.
    let o = run(
        &[
            "identify",
            "runs/a.mcap",
            "--rig",
            rig,
            "--window-s",
            "10",
            "--cold-starts",
            "--format",
            "json",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let single: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(single["batch_table"]["rows"], serde_json::json!(rows));
    assert_eq!(single["windows"].as_array().unwrap().len(), good.len());
}
