//! `rigscope identify --batch 'runs/**/*.mcap' --rig RIG --out fits.csv`:
//! fit every matching recording (each corner, each `--window-s` window)
//! on all cores into one table, skipping files the table already holds
//! with the same content, and reporting broken files without stopping.
//! The policy (glob, hash, columns, resume) is `identify::batch`; this
//! file walks, reads, runs the workers and writes.

use super::identify::{IdentifyArgs, MAX_FIT_VALUES, plan_segments};
use super::identify_batch_table::Table;
use super::identify_load::{FitData, Wanted};
use anyhow::{Context, Result, bail};
use rigscope::analysis::road::{RoadReport, RoadSummary};
use rigscope::identify::batch::{
    self, ColumnType, ContentHash, Glob, RoadCells, Row, RowKey, TableFormat,
};
use rigscope::identify::{
    self, DEFAULT_KEYS, Dataset, FitChannels, Identification, Options, TemperatureChannel,
    WindowSpan, parameter_name,
};
use rigscope::model::Model;
use rigscope::recording::{ChannelGroup, SampleBlock, recording_info_from, utc};
use rigscope::rig::Rig;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One fitted (or failed) row, owned, as a worker hands it back.
pub(super) struct RowData {
    pub key: RowKey,
    pub fit: Result<Identification, String>,
    pub quantities: Vec<(String, String)>,
    pub temperature_mean: Option<f64>,
    pub road: RoadCells,
    /// Why the road estimate failed (the fit did not: the row is kept,
    /// its road columns null).
    pub road_error: Option<String>,
}

/// What became of one file.
enum Outcome {
    Fitted(Vec<RowData>),
    /// Already in the table with this content hash (and whether a row
    /// of it there is an error).
    Skipped {
        failed: bool,
    },
    /// Unreadable: one error row.
    Broken(Box<RowData>),
}

/// What every worker shares.
pub(super) struct Job<'a> {
    pub rig: &'a Rig,
    pub options: &'a Options,
    pub keys_given: bool,
    /// `--window-s`: each file's windows, streamed.
    pub span: Option<WindowSpan>,
    /// (file, content hash) already in the table: whether it failed.
    done: &'a BTreeMap<(String, String), bool>,
    max_fit_samples: Option<usize>,
    pub road_segment_m: f64,
}

pub(super) fn run(args: &IdentifyArgs, rig: &Rig, options: &Options) -> Result<()> {
    let out = args
        .out
        .as_ref()
        .context("--batch needs --out fits.csv, fits.jsonl or fits.parquet")?;
    let format = table_format(out)?;
    let pattern = args.file.to_string_lossy().to_string();
    let glob = Glob::parse(&pattern)?;
    let files = walk(&glob)?;
    if files.is_empty() {
        bail!(
            "--batch {pattern}: no file matches (searched under {})",
            glob.root()
        );
    }
    let params = parameter_columns(options, !args.fit.is_empty());
    let columns = batch::columns(&params);
    let plot = super::identify_drift::check(args)?;
    let (mut table, done) = Table::open(out, format, &columns)?;
    let job = Job {
        rig,
        options,
        keys_given: !args.fit.is_empty(),
        span: (args.window_s)
            .map(|w| super::identify_windows::window_span(args, w))
            .transpose()?,
        done: &done,
        max_fit_samples: args.max_fit_samples,
        road_segment_m: args.road_segment_m,
    };
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    reuse_freed_memory();
    let tally = run_workers(&job, &files, jobs.max(1), |outcome| {
        table.write(&outcome_rows(outcome), &params)
    })?;
    table.finish(&columns)?;
    if let Some(plot) = plot {
        super::identify_drift::draw(&plot, out, format, &columns, args.force)?;
    }
    eprintln!(
        "{} recording(s): {} fitted ({} rows), {} already in {}, {} failed",
        files.len(),
        tally.fitted,
        tally.rows,
        tally.skipped,
        out.display(),
        tally.failed.len()
    );
    if tally.road_failed > 0 {
        eprintln!(
            "{} row(s) fitted without their road (road_class, road_gd_n0_m3, speed_mean_kmh \
             left empty: the road estimate failed)",
            tally.road_failed
        );
    }
    if !tally.failed.is_empty() {
        bail!(
            "{} of {} recording(s) or fits failed (rows with an error in {}): {}",
            tally.failed.len(),
            files.len(),
            out.display(),
            tally.failed.join("; ")
        );
    }
    Ok(())
}

/// Keeps freed memory in the process for the next fit. Each fit allocates
/// and frees the same buffers of a few MB (a 60 s, 1 kHz recording's
/// columns, residuals and Jacobian); by default glibc hands those back to
/// the kernel at each free (mmap above its threshold, and trimming the
/// heap top), so the next fit faults every page in again. Measured on 20
/// recordings of 60 s with --jobs 2 (`.ci/bench-batch`): 156,000 page
/// faults and 2.3-2.5 CPU s before, 21,000 and 1.9-2.1 CPU s with this, the
/// same table. Allocations over 32 MiB (glibc's largest threshold) are
/// still mapped and unmapped.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn reuse_freed_memory() {
    // SAFETY: mallopt only sets allocator parameters, before the worker
    // threads start. A refusal (0) leaves glibc's defaults: slower, no
    // other change.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn reuse_freed_memory() {}

/// One fit of a single-file `identify`: its plan, result and data.
pub(super) type FileFit<'a> = (&'a FitChannels, &'a Identification, &'a [Dataset]);

/// The rows `identify --batch` writes for this one file and its fits, as
/// `identify --format json` reports them under `batch_table`: `columns`
/// (each `{name, type}`: string, long, double or boolean, the Parquet
/// table's) and `rows` (objects over them). `examples/spark_identify.py`
/// builds the batch table from these. `road` is the road report of
/// `fits` (its corners in their order), when the recording has one.
pub(super) fn file_table(
    args: &IdentifyArgs,
    rig: &Rig,
    fits: &[FileFit],
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    starts: &[Option<i64>],
    road: Option<&RoadReport>,
) -> Result<serde_json::Value> {
    let options = Options {
        keys: args
            .fit
            .iter()
            .map(|k| super::identify::dotted_key(rig, k))
            .collect::<Result<_>>()?,
        ..Options::default()
    };
    let params = parameter_columns(&options, !args.fit.is_empty());
    let name = args.file.to_string_lossy().to_string();
    let (content_hash, start_time) =
        hash_and_start(&args.file).with_context(|| format!("reading {name}"))?;
    let names = Model::from_rig(rig)?.ss.corner_names;
    let slice = (args.from_s, args.to_s);
    let mut rows = Vec::new();
    for (i, (plan, result, segments)) in fits.iter().enumerate() {
        let samples: usize = segments.iter().map(|d| d.samples()).sum();
        let rate_hz = segments.first().map_or(f64::NAN, |d| d.rate_hz);
        let key = RowKey {
            file: name.clone(),
            content_hash: content_hash.clone(),
            rig: rig.name.clone(),
            start_time: start_time.clone(),
            corner: names
                .get(plan.stage.unwrap_or(0))
                .copied()
                .unwrap_or("")
                .to_string(),
            harvester: plan.stage,
            from_s: slice.0.unwrap_or(0.0),
            to_s: slice.1.unwrap_or(samples as f64 / rate_hz),
            samples,
        };
        let row = Row {
            key,
            fit: Ok(result),
            quantities: plan
                .outputs
                .iter()
                .map(|o| (o.name.clone(), o.quantity.clone()))
                .collect(),
            temperature_mean: temperature_mean((groups, blocks), starts, plan.group, slice),
            road: road
                .and_then(|r| r.corners.get(i))
                .map_or_else(RoadCells::default, road_cells),
        };
        rows.push(serde_json::Value::Object(row.to_json(&params)));
    }
    Ok(typed_table(&params, rows))
}

/// `{"columns": [{name, type}], "rows": rows}` over `params`' columns.
fn typed_table(params: &[String], rows: Vec<serde_json::Value>) -> serde_json::Value {
    let columns: Vec<serde_json::Value> = batch::columns(params)
        .into_iter()
        .map(|c| serde_json::json!({"name": c, "type": ColumnType::of(&c).name()}))
        .collect();
    serde_json::json!({ "columns": columns, "rows": rows })
}

/// The `batch_table` of a single-file `identify --window-s --format
/// json`: its window rows as `--batch --window-s` writes them.
pub(super) fn rows_table(
    args: &IdentifyArgs,
    rig: &Rig,
    rows: &[RowData],
) -> Result<serde_json::Value> {
    let keys: Vec<String> = (args.fit.iter())
        .map(|k| super::identify::dotted_key(rig, k))
        .collect::<Result<_>>()?;
    let options = Options {
        keys,
        ..Options::default()
    };
    let params = parameter_columns(&options, !args.fit.is_empty());
    let rows = (rows.iter())
        .map(|r| serde_json::Value::Object(as_row(r).to_json(&params)))
        .collect();
    Ok(typed_table(&params, rows))
}

/// A corner's road columns from its summary in the road report.
fn road_cells(c: &RoadSummary) -> RoadCells {
    RoadCells {
        class: c.class.clone(),
        gd_n0_m3: c.gd_n0_m3,
        speed_mean_kmh: (c.duration_s > 0.0).then_some(c.mean_speed_kmh),
    }
}

/// The road columns of one fitted slice: null without a `vehicle_speed`
/// channel or off a road-test corner (a fit of no suspension stage); the
/// road report of `identify` over the slice else (counted from the fit
/// group's entry of `starts`, else its first block's first sample).
pub(super) fn slice_road(
    rig: &Rig,
    plan: &FitChannels,
    result: &Identification,
    data: (&[ChannelGroup], &[SampleBlock]),
    slice: (Option<f64>, Option<f64>),
    starts: &[Option<i64>],
    segment_m: f64,
) -> Result<RoadCells> {
    if plan.stage.is_none() || !super::identify_road::has_speed(data.0) {
        return Ok(RoadCells::default());
    }
    let fits = [(plan, result)];
    let report = super::identify_road::report(rig, &fits, data, slice, starts, segment_m)?;
    Ok(report
        .as_ref()
        .and_then(|r| r.corners.first())
        .map_or_else(RoadCells::default, road_cells))
}

fn table_format(out: &Path) -> Result<TableFormat> {
    match out.extension().and_then(|e| e.to_str()) {
        Some("csv") => Ok(TableFormat::Csv),
        Some("jsonl") => Ok(TableFormat::Jsonl),
        Some("parquet") => Ok(TableFormat::Parquet),
        _ => bail!(
            "--out {}: give a .csv, .jsonl or .parquet file",
            out.display()
        ),
    }
}

/// The parameter columns: the `--fit` keys, else the whole rig's default
/// keys (a road test's stage fills bl_tm, c2 and k2 of them).
fn parameter_columns(options: &Options, keys_given: bool) -> Vec<String> {
    let keys: Vec<String> = if keys_given {
        options.keys.clone()
    } else {
        DEFAULT_KEYS.iter().map(|k| k.to_string()).collect()
    };
    let mut names: Vec<String> = keys.iter().map(|k| parameter_name(k, Some(0))).collect();
    names.dedup();
    names
}

/// Every file under the glob's root that it matches, sorted.
fn walk(glob: &Glob) -> Result<Vec<PathBuf>> {
    let root = PathBuf::from(glob.root());
    let mut out = Vec::new();
    let mut stack = vec![root.clone()];
    if root.is_file() {
        stack.clear();
        out.push(root.clone());
    }
    while let Some(dir) = stack.pop() {
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("listing {}", dir.display()))?;
        for entry in entries {
            let entry = entry.with_context(|| format!("listing {}", dir.display()))?;
            let path = entry.path();
            if entry.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(path);
            } else {
                out.push(path);
            }
        }
    }
    out.retain(|p| glob.matches(&p.to_string_lossy()));
    out.sort();
    Ok(out)
}

#[derive(Default)]
struct Tally {
    fitted: usize,
    rows: usize,
    skipped: usize,
    failed: Vec<String>,
    /// Fitted rows whose road estimate failed.
    road_failed: usize,
}

/// Fit `files` on `jobs` threads; `write` takes each outcome on this
/// thread as it arrives (bounded queues both ways).
fn run_workers(
    job: &Job,
    files: &[PathBuf],
    jobs: usize,
    mut write: impl FnMut(&Outcome) -> Result<()>,
) -> Result<Tally> {
    let (todo_tx, todo_rx) = crossbeam_channel::bounded::<&PathBuf>(jobs);
    let (done_tx, done_rx) = crossbeam_channel::bounded::<(&PathBuf, Outcome)>(jobs);
    let mut tally = Tally::default();
    std::thread::scope(|s| -> Result<()> {
        s.spawn(move || {
            for f in files {
                if todo_tx.send(f).is_err() {
                    return;
                }
            }
        });
        for _ in 0..jobs {
            let (rx, tx) = (todo_rx.clone(), done_tx.clone());
            s.spawn(move || {
                for path in rx {
                    if tx.send((path, fit_file(job, path))).is_err() {
                        return;
                    }
                }
            });
        }
        drop((todo_rx, done_tx));
        for (k, (path, outcome)) in done_rx.iter().enumerate() {
            note(&mut tally, k + 1, files.len(), path, &outcome);
            write(&outcome)?;
        }
        Ok(())
    })?;
    Ok(tally)
}

/// Progress on stderr, and the tally.
fn note(tally: &mut Tally, k: usize, n: usize, path: &Path, outcome: &Outcome) {
    let shown = path.display();
    match outcome {
        Outcome::Skipped { failed } => {
            tally.skipped += 1;
            eprintln!("[{k}/{n}] {shown}: already in the table, same content");
            if *failed {
                tally.failed.push(format!(
                    "{shown}: failed before (its error row is in the table)"
                ));
            }
        }
        Outcome::Broken(row) => {
            let why = row.fit.as_ref().err().cloned().unwrap_or_default();
            eprintln!("[{k}/{n}] {shown}: FAILED: {why}");
            tally.failed.push(format!("{shown}: {why}"));
        }
        Outcome::Fitted(rows) => {
            tally.fitted += 1;
            tally.rows += rows.len();
            let bad: Vec<&RowData> = rows.iter().filter(|r| r.fit.is_err()).collect();
            eprintln!(
                "[{k}/{n}] {shown}: {} row(s), {} failed",
                rows.len(),
                bad.len()
            );
            for r in bad {
                let why = r.fit.as_ref().err().cloned().unwrap_or_default();
                let at = format!("{shown} corner {:?} {}", r.key.corner, span(&r.key));
                tally.failed.push(format!("{at}: {why}"));
            }
            for r in rows {
                if let Some(why) = &r.road_error {
                    tally.road_failed += 1;
                    eprintln!(
                        "[{k}/{n}] {shown} corner {:?} {}: no road: {why}",
                        r.key.corner,
                        span(&r.key)
                    );
                }
            }
        }
    }
}

/// A row's slice as the progress says it: `from-to s`, or `from s on`.
fn span(key: &RowKey) -> String {
    if key.to_s.is_finite() {
        format!("{}-{} s", key.from_s, key.to_s)
    } else {
        format!("{} s on", key.from_s)
    }
}

/// Read, hash and fit one file.
fn fit_file(job: &Job, path: &Path) -> Outcome {
    let name = path.to_string_lossy().to_string();
    let mut key = RowKey {
        file: name.clone(),
        content_hash: String::new(),
        rig: job.rig.name.clone(),
        start_time: String::new(),
        corner: String::new(),
        harvester: None,
        from_s: f64::NAN,
        to_s: f64::NAN,
        samples: 0,
    };
    let broken = |key: RowKey, e: anyhow::Error| {
        Outcome::Broken(Box::new(RowData {
            key,
            fit: Err(format!("{e:#}")),
            quantities: Vec::new(),
            temperature_mean: None,
            road: RoadCells::default(),
            road_error: None,
        }))
    };
    match hash_and_start(path).with_context(|| format!("reading {name}")) {
        Ok((hash, start)) => (key.content_hash, key.start_time) = (hash, start),
        Err(e) => return broken(key, e),
    }
    if let Some(&failed) = job.done.get(&(key.file.clone(), key.content_hash.clone())) {
        return Outcome::Skipped { failed };
    }
    match fit_recording(job, path, &key) {
        Ok(rows) => Outcome::Fitted(rows),
        Err(e) => broken(key, e),
    }
}

/// Every corner's (or the whole rig's) rows of one readable file.
fn fit_recording(job: &Job, path: &Path, key: &RowKey) -> Result<Vec<RowData>> {
    if let Some(span) = job.span {
        return super::identify_batch_windows::fit_windows(job, path, key, span);
    }
    // Only the fitted groups (and the temperature's), whole: the fit
    // refuses more samples than it takes (`fit_slice`).
    let wanted = Wanted {
        slice: Default::default(),
        limit: None,
        every_group: false,
    };
    let FitData { groups, blocks, .. } = super::identify_load::read(path, job.rig, &wanted)?;
    let mut plans = FitChannels::find_corners(job.rig, &groups)?;
    if plans.is_empty() {
        plans.push(FitChannels::find(job.rig, &groups)?);
    }
    let names = Model::from_rig(job.rig)?.ss.corner_names;
    let mut rows = Vec::new();
    for plan in &plans {
        let mut key = key.clone();
        key.harvester = plan.stage;
        key.corner = names
            .get(plan.stage.unwrap_or(0))
            .copied()
            .unwrap_or("")
            .to_string();
        rows.push(fit_slice(job, plan, (&groups, &blocks), (None, None), key));
    }
    Ok(rows)
}

fn fit_slice(
    job: &Job,
    plan: &FitChannels,
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    slice: (Option<f64>, Option<f64>),
    mut key: RowKey,
) -> RowData {
    let quantities = plan
        .outputs
        .iter()
        .map(|o| (o.name.clone(), o.quantity.clone()))
        .collect();
    let mut fit = || -> Result<Identification> {
        let segments = plan_segments(plan, groups, blocks, slice, None)?;
        let samples: usize = segments.iter().map(|d| d.samples()).sum();
        key.samples = samples;
        key.from_s = slice.0.unwrap_or(0.0);
        key.to_s = slice.1.unwrap_or(samples as f64 / segments[0].rate_hz);
        let limit = job
            .max_fit_samples
            .unwrap_or(MAX_FIT_VALUES / plan.outputs.len().max(1));
        if samples > limit {
            bail!("{samples} samples are more than one fit takes ({limit}): add --window-s");
        }
        let opts = plan.options(job.rig, job.options, job.keys_given);
        let mut r = identify::identify(job.rig, &segments, &opts)?;
        plan.name_results(&Model::from_rig(job.rig)?.ss, &mut r);
        Ok(r)
    };
    let fit = fit().map_err(|e| format!("{e:#}"));
    // The groups are read whole here: each slice counts from the first block.
    let temperature_mean = temperature_mean((groups, blocks), &[], plan.group, slice);
    let (road, road_error) = match &fit {
        Ok(r) => match slice_road(
            job.rig,
            plan,
            r,
            (groups, blocks),
            slice,
            &[],
            job.road_segment_m,
        ) {
            Ok(road) => (road, None),
            Err(e) => (RoadCells::default(), Some(format!("{e:#}"))),
        },
        Err(_) => (RoadCells::default(), None),
    };
    RowData {
        key,
        fit,
        quantities,
        temperature_mean,
        road,
        road_error,
    }
}

/// Mean of the recording's temperature channel over the slice (seconds
/// from the channel group's first sample: its entry in `starts`, the
/// reader's, when the blocks were read from the slice on; else the first
/// block's).
fn temperature_mean(
    (groups, blocks): (&[ChannelGroup], &[SampleBlock]),
    starts: &[Option<i64>],
    fit_group: usize,
    (from_s, to_s): (Option<f64>, Option<f64>),
) -> Option<f64> {
    let tc = TemperatureChannel::find(groups, fit_group)?;
    let width = groups[tc.group].channels.len().max(1);
    let mine = || blocks.iter().filter(|b| usize::from(b.group) == tc.group);
    let t0 = match starts.get(tc.group).copied().flatten() {
        Some(t0) => t0,
        None => mine().find_map(|b| b.t_source_ns.first().copied())?,
    };
    let (lo, hi) = (
        from_s.unwrap_or(f64::NEG_INFINITY),
        to_s.unwrap_or(f64::INFINITY),
    );
    let (mut sum, mut n) = (0.0, 0usize);
    for b in mine() {
        for (t, row) in b.t_source_ns.iter().zip(b.values.chunks_exact(width)) {
            let s = (t - t0) as f64 * 1e-9;
            if (lo..hi).contains(&s) && row[tc.column].is_finite() {
                sum += row[tc.column];
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// The rows of an outcome, as the table writes them.
fn outcome_rows(outcome: &Outcome) -> Vec<Row<'_>> {
    let rows: Vec<&RowData> = match outcome {
        Outcome::Skipped { .. } => Vec::new(),
        Outcome::Broken(r) => vec![r.as_ref()],
        Outcome::Fitted(rows) => rows.iter().collect(),
    };
    rows.into_iter().map(as_row).collect()
}

fn as_row(r: &RowData) -> Row<'_> {
    Row {
        key: r.key.clone(),
        fit: r.fit.as_ref().map_err(Clone::clone),
        quantities: r.quantities.clone(),
        temperature_mean: r.temperature_mean,
        road: r.road.clone(),
    }
}

/// A file's content hash, read in 1 MiB pieces (a whole recording is
/// never held), and an `.mcap`'s start time from its summary ("" when it
/// has none or is not an `.mcap`).
pub(super) fn hash_and_start(path: &Path) -> std::io::Result<(String, String)> {
    use std::fs::File;
    use std::io::Read;
    let mut file = File::open(path)?;
    let (mut hash, mut len, mut piece) = (ContentHash::default(), 0u64, vec![0u8; 1 << 20]);
    loop {
        let n = file.read(&mut piece)?;
        if n == 0 {
            break;
        }
        hash.update(&piece[..n]);
        len += n as u64;
    }
    let is_mcap = path.extension().and_then(|e| e.to_str()) == Some("mcap");
    let mut start = String::new();
    if is_mcap && let Ok(info) = recording_info_from(std::io::BufReader::new(File::open(path)?)) {
        start = utc(info.start_time_ns);
    }
    Ok((hash.finish(len), start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rigscope::recording::ChannelInfo;

    /// A temperature channel rising 1 degree a second from t = 0, read from
    /// the 10 s slice start on (as `identify --from-s 10` reads an .mcap).
    fn from_ten_seconds() -> (Vec<ChannelGroup>, Vec<SampleBlock>) {
        let groups = vec![ChannelGroup {
            name: "daq".into(),
            channels: vec![ChannelInfo::new("coil_temp", "temperature", "degC")],
        }];
        let mut block = SampleBlock::new(0, 0, 0);
        for k in 10_000..40_000i64 {
            block.t_source_ns.push(k * 1_000_000);
            block.values.push(k as f64 * 1e-3);
        }
        (groups, vec![block])
    }

    #[test]
    fn the_temperature_mean_counts_its_slice_from_the_group_s_first_sample() {
        let (groups, blocks) = from_ten_seconds();
        let slice = (Some(10.0), Some(20.0));
        let data = (groups.as_slice(), blocks.as_slice());
        // The reader's start of the group: 0 s, so the slice is 10-20 s.
        let mean = temperature_mean(data, &[Some(0)], 0, slice).unwrap();
        assert!((mean - 15.0).abs() < 1e-3, "{mean}");
        // Without it, the first block's time is the origin (a file read
        // whole): 10 s later.
        let whole = temperature_mean(data, &[], 0, slice).unwrap();
        assert!((whole - 25.0).abs() < 1e-3, "{whole}");
    }
}
