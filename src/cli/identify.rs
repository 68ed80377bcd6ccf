//! `rigscope identify`: fit the rig's coupling, damping and stiffness to a
//! recording (any file rigscope reads), with intervals, and write the
//! fitted rig file.

use super::RigArgs;
use super::frf::sig;
use super::recordings::{conclude, run_pipeline};
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use rigscope::identify::{self, Dataset, FitChannels, Identification, Options};
use rigscope::model::Model;
use rigscope::model::frf::{self, InputPattern};
use rigscope::pipeline::{MemorySink, SinkSpec, Source};
use rigscope::recording::{ChannelGroup, SampleBlock};
use rigscope::rig::{FileFormat, Rig};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml --format json
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml --fit bl_tm,c2_ns_per_m \\
      --from-s 5 --to-s 25
  rigscope identify recordings/daq.csv --rig rigs/thesis-2dof-bench.toml \\
      --write-rig fitted.toml
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml --viewer spawn
  rigscope identify recordings/hammer.csv --rig rigs/thesis-2dof-hammer.toml \\
      --modal --output a_top --to-hz 40
  rigscope identify recordings/shaker-table-3-1.mcap \\
      --rig rigs/thesis-2dof-halbach.toml --window-s 10 --format csv
  rigscope identify recordings/road-quarter-car.mcap \\
      --rig rigs/quarter-car-road.toml
  rigscope identify --batch 'recordings/road-*.mcap' \\
      --rig rigs/quarter-car-road.toml --out fits.csv

The input is the base motion channel (quantity base_displacement, else base_acceleration,
integrated inside the model); the outputs are every channel of the same clock the model
predicts (voltage, current, force, relative_displacement, relative_velocity, top_/bottom_
displacement and acceleration), each weighted by its own noise level. Defaults fit bl_tm,
c1_ns_per_m, c2_ns_per_m, k1_n_per_m and k2_n_per_m; --fit takes any numeric rig keys.

A road test has no base motion: then the input is a corner's wheel motion (bottom_acceleration,
else bottom_displacement) and the fit is that corner's suspension stage (the body-side mass with
the spring, damper and harvester to the wheel), from the corner's top_acceleration, relative
displacement/velocity, voltage, current and force channels. Defaults fit bl_tm, c2_ns_per_m and
k2_n_per_m (add m2_kg with --fit when the corner load is unknown); the tyre is not identifiable
without the road. A half or full car's channels carry `harvester = N` for their corner: each
corner is fitted from its own channels (one table per corner; JSON {\"corners\":[...]}), its
body-side mass the body's static share on it (exact when the pitch inertia is m a b, the corners
then independent; an approximation otherwise). On a four-poster, with every wheel's
base_displacement recorded (`harvester = N`), the whole car is fitted jointly instead: bl_tm and
c2/k2 per axle (model.front., model.rear.), and the body's heave, pitch and roll modes.

With a vehicle_speed channel (m/s or km/h) a road test also gets the road under each corner,
estimated from the wheel and body accelerations and the tyre: its ISO 8608 G_d(n0) and class A-H
per --road-segment-m of road, the energy harvested per km, the mean power per speed band and the
ISO 2631-1 W_k comfort (JSON: \"road\"); without one it says so in one line.

--batch takes FILE as a glob ('runs/**/*.mcap', quoted) and writes one row per recording, corner
and --window-s window to --out (.csv, .jsonl or .parquet): file, content hash, start time, rig,
each parameter with std and 95 % interval, NRMSE per output quantity, mean temperature. It fits
--jobs recordings at once (default: the cores), reports a broken file as a row with its error
and goes on (the exit code is then 1), and resumes: a file already in --out with the same
content hash is not refitted. A .parquet table is written when the batch ends (its rows wait in
a hidden .NAME.partial.csv beside it, which a stopped batch leaves and the next run resumes
from). With --window-s each recording is streamed window by window as a single-file
--window-s is (an .mcap in bounded memory), every window fitted cold (--cold-starts). With
--format json a single-file identify adds `batch_table`: the rows and typed columns --batch
writes for that file (with --window-s --cold-starts, its window rows; examples/spark_identify.py
maps it over a fleet with PySpark).

--modal is the impact-hammer test instead (thesis Fig 3.6-3.7): no fit, no model; the hammer
force (quantity impact_force, else force, or --input) in, every acceleration channel of its
clock (or --output) out; H1 and coherence averaged over the hits, and per resonance its natural
frequency, half-power loss factor (eq 3.9) and damping ratio.

--window-s W fits each W-second window in turn (every --step-s, default W): one row per window
as a table, --format csv, or --format json ({\"windows\":[{\"from_s\",\"to_s\",\"parameters\",\"fit\",...}]}),
progress on stderr. Each window starts from the previous window's estimate unless that one failed
or did not converge (--cold-starts: from the rig's values). A read error (a damaged chunk) keeps
the windows fitted before it: they are printed, and the JSON's batch_table gets an error row for
the rest. An .mcap is streamed chunk by chunk, so memory is bounded by one window
whatever the recording's length; .csv, .wav and .log files are decoded whole first. A window that
cannot be fitted (too few samples, a flat channel, a gap over all of it) is a row with its reason,
and the exit code is 1 when any window failed. A temperature channel gets its window mean in each
row: the first channel of quantity temperature, else of unit C, degC, °C or K, else whose name
contains \"temp\" (the fit's group first, then the others).

Without --window-s one fit takes at most --max-fit-samples samples of the fit's group (default
1000000 / the output channels: 100000 samples, 50 s at 2 kHz, with 10 outputs; 333333 with 3).
The fit's working set is about 190 bytes per sample and output channel, so the default stays near
200 MB, well inside 256 MB. A longer recording or --from-s/--to-s slice is refused with the limit
and the way out (--window-s, --from-s/--to-s, or a larger --max-fit-samples).")]
pub struct IdentifyArgs {
    /// The recording: .mcap, or .csv, .wav, .log (candump) through the rig's mapping.
    pub file: PathBuf,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Rig keys to fit, comma separated (`bl_tm`, `model.m1_kg`, ...).
    #[arg(long, value_name = "KEYS", value_delimiter = ',')]
    pub fit: Vec<String>,
    /// Start of the data used, seconds from the first sample.
    #[arg(long, value_name = "T0")]
    pub from_s: Option<f64>,
    /// End of the data used, seconds from the first sample.
    #[arg(long, value_name = "T1")]
    pub to_s: Option<f64>,
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// Write the rig file with the fitted values (intervals in comments).
    #[arg(long, value_name = "OUT.toml")]
    pub write_rig: Option<PathBuf>,
    /// Overwrite an existing --write-rig file (and the view's .rrd, and
    /// the --plot figure).
    #[arg(long)]
    pub force: bool,
    /// Show the recording with the fitted model, residuals and parameter
    /// bands: spawn (saves FILE.fit.rrd without a viewer or display) |
    /// connect | connect=URL | save=FILE.rrd | none.
    #[arg(
        long,
        value_name = "TARGET",
        default_value = "none",
        conflicts_with = "modal"
    )]
    pub viewer: String,
    /// Impact-hammer modal analysis: natural frequencies, loss factors and
    /// damping ratios from force in, accelerations out (no fit).
    #[arg(long, conflicts_with_all = ["fit", "write_rig"])]
    pub modal: bool,
    /// --modal: the hammer force channel (default: the channel of quantity
    /// impact_force, else force).
    #[arg(long, value_name = "CHANNEL", requires = "modal")]
    pub input: Option<String>,
    /// --modal: response channels, comma separated (default: every
    /// acceleration channel of the input's clock).
    #[arg(
        long,
        value_name = "CH1,CH2",
        value_delimiter = ',',
        requires = "modal"
    )]
    pub output: Vec<String>,
    /// --modal: lowest frequency searched for resonances, Hz (default 0.3).
    #[arg(long, value_name = "F0", requires = "modal")]
    pub from_hz: Option<f64>,
    /// --modal: highest frequency searched, Hz (default: where the hammer's
    /// force spectrum has fallen 10 dB, at most 0.45 x the rate).
    #[arg(long, value_name = "F1", requires = "modal")]
    pub to_hz: Option<f64>,
    /// Fit each window of this many seconds in turn (one estimate per
    /// window; an .mcap is streamed, in bounded memory).
    #[arg(
        long,
        value_name = "SECONDS",
        conflicts_with_all = ["modal", "write_rig", "viewer"]
    )]
    pub window_s: Option<f64>,
    /// --window-s: seconds from one window's start to the next (default:
    /// the window length, windows side by side).
    #[arg(long, value_name = "SECONDS", requires = "window_s")]
    pub step_s: Option<f64>,
    /// --window-s: fit every window from the rig's values, as --batch
    /// does, not from the previous window's estimate (slower; each row
    /// then depends on its window alone).
    #[arg(long, requires = "window_s")]
    pub cold_starts: bool,
    /// Most samples one fit (without --window-s) takes; a longer recording
    /// or slice is refused. Default: 1000000 / the number of output
    /// channels (100000 samples with 10 outputs, 333333 with 3), about
    /// 200 MB of the fit's working set. Raise it only with the memory to
    /// match (about 190 bytes per sample and output channel).
    #[arg(long, value_name = "N")]
    pub max_fit_samples: Option<usize>,
    /// FILE is a glob of recordings ('runs/**/*.mcap', quoted): fit each
    /// (every corner, every --window-s window) into the --out table.
    #[arg(
        long,
        requires = "out",
        conflicts_with_all = ["modal", "write_rig", "viewer", "from_s", "to_s"]
    )]
    pub batch: bool,
    /// --batch: the table, .csv, .jsonl or .parquet; rows already there for a file
    /// with the same content are kept and the file is not refitted.
    #[arg(long, value_name = "FITS.csv", requires = "batch")]
    pub out: Option<PathBuf>,
    /// --batch: recordings fitted at once (default: the cores).
    #[arg(long, value_name = "N", requires = "batch")]
    pub jobs: Option<usize>,
    /// --batch: draw Bl's drift across the fleet from the whole table
    /// (resumed rows too), .png or .svg: against start time and mean
    /// temperature, one series per rig (car) and corner.
    #[arg(long, value_name = "DRIFT.png", requires = "batch")]
    pub plot: Option<PathBuf>,
    /// A road test with a vehicle_speed channel: the length of road each
    /// ISO 8608 class is estimated over, m.
    #[arg(long, value_name = "M", default_value_t = 100.0)]
    pub road_segment_m: f64,
}

/// Samples times output channels one fit takes by default. Measured: the
/// fit's peak resident memory grows by 1.93 KB per sample with 10 output
/// channels (50 MB at 20000 samples, 128 MB at 60000, 244 MB at 120000;
/// about 12 MB of it does not grow), so 1e6 keeps one fit near 200 MB,
/// well inside 256 MB.
pub const MAX_FIT_VALUES: usize = 1_000_000;

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Table,
    Json,
    /// --window-s: one row per window.
    Csv,
}

/// A dotted rig key from what users type: `bl_tm` -> `harvester.bl_tm`.
pub fn dotted_key(rig: &Rig, key: &str) -> Result<String> {
    if rig.value(key).is_some() {
        return Ok(key.to_string());
    }
    let matches: Vec<String> = rig
        .numeric_keys()
        .into_iter()
        .filter(|k| k.rsplit('.').next() == Some(key))
        .collect();
    match matches.as_slice() {
        [one] => Ok(one.clone()),
        [] => bail!(
            "--fit {key}: {} has no such numeric key (keys: {})",
            rig.origin,
            rig.numeric_keys().join(", ")
        ),
        many => bail!(
            "--fit {key}: ambiguous in {}: {}",
            rig.origin,
            many.join(", ")
        ),
    }
}

pub fn run(args: &IdentifyArgs) -> Result<()> {
    if args.modal {
        return super::modal::run(args);
    }
    let rig = args.rig.load()?;
    rig.model_for("identify")?;
    let mut options = Options::default();
    if !args.fit.is_empty() {
        options.keys = args
            .fit
            .iter()
            .map(|k| dotted_key(&rig, k))
            .collect::<Result<_>>()?;
    }
    if args.batch {
        return super::identify_batch::run(args, &rig, &options);
    }
    warn_rig_differs(&args.file, &rig);
    if let Some(window_s) = args.window_s {
        return super::identify_windows::run(args, &rig, &options, window_s);
    }
    if args.format == Format::Csv {
        bail!("--format csv is one row per window: add --window-s");
    }
    let wanted = super::identify_load::Wanted::of(args);
    let super::identify_load::FitData {
        groups,
        blocks,
        starts,
    } = super::identify_load::read(&args.file, &rig, &wanted)?;
    if let Some(plan) = FitChannels::find_joint(&rig, &groups)
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("{}", args.file.display()))?
    {
        let data = (groups.as_slice(), blocks.as_slice());
        let t0 = starts.get(plan.group).copied().flatten();
        return super::identify_joint::run(args, &rig, &options, &plan, data, t0);
    }
    let corners = FitChannels::find_corners(&rig, &groups)
        .with_context(|| format!("{}", args.file.display()))?;
    if corners.len() > 1 {
        let slice = (args.from_s, args.to_s);
        let data = (groups.as_slice(), blocks.as_slice());
        return super::identify_corners::run(args, &rig, &options, &corners, data, slice, &starts);
    }
    let (segments, plan) = segments(&rig, &groups, &blocks, (args.from_s, args.to_s), &starts)
        .with_context(|| format!("{}", args.file.display()))?;
    let options = plan.options(&rig, &options, !args.fit.is_empty());
    if plan.stage.is_some() {
        eprintln!("{}", plan.describe());
    }
    let mut result = identify::identify(&rig, &segments, &options)
        .with_context(|| format!("identifying {} from {}", rig.name, args.file.display()))?;
    plan.name_results(&Model::from_rig(&rig)?.ss, &mut result);
    if let Some(warning) = poor_fit_warning(&result) {
        eprintln!("{warning}");
    }
    let road = match plan.stage {
        Some(_) => {
            let data = (groups.as_slice(), blocks.as_slice());
            let slice = (args.from_s, args.to_s);
            let fits = [(&plan, &result)];
            super::identify_road::report(&rig, &fits, data, slice, &starts, args.road_segment_m)?
        }
        None => None,
    };
    match args.format {
        Format::Json => {
            let mut v = serde_json::to_value(&result)?;
            if let Some(road) = &road {
                v["road"] = serde_json::to_value(road)?;
            }
            let fits = [(&plan, &result, segments.as_slice())];
            let data = (groups.as_slice(), blocks.as_slice());
            v["batch_table"] =
                super::identify_batch::file_table(args, &rig, &fits, data, &starts, road.as_ref())?;
            println!("{}", serde_json::to_string_pretty(&v)?)
        }
        Format::Table | Format::Csv => {
            print!("{}", table(&rig, &result, &segments)?);
            if let Some(road) = &road {
                print!("{}", super::identify_road::table(road));
            }
        }
    }
    if let Some(out) = &args.write_rig {
        write_rig(&rig, &result, out, args.force)?;
        eprintln!("wrote {}", out.display());
    }
    let shown = super::identify_view::Shown {
        rig: &rig,
        result: &result,
        groups: &groups,
        blocks: &blocks,
        segments: &segments,
        plan: &plan,
    };
    super::identify_view::show(&args.viewer, &args.file, args.force, &shown)?;
    Ok(())
}

/// Above this NRMSE on any channel the fit explains little of it: the
/// residual's RMS is over half the channel's (under 75 % of its power
/// explained). A rig that matches its recording fits well below it.
pub const POOR_FIT_NRMSE: f64 = 0.5;

/// A warning when a converged fit still explains little of the data.
pub(super) fn poor_fit_warning(r: &Identification) -> Option<String> {
    let poor: Vec<String> = r
        .fit
        .nrmse
        .iter()
        .filter(|(_, e)| e.is_nan() || **e > POOR_FIT_NRMSE)
        .map(|(channel, e)| format!("{channel} {e:.2}"))
        .collect();
    if poor.is_empty() {
        return None;
    }
    Some(format!(
        "warning: the fit explains little of the data: NRMSE {} (above {POOR_FIT_NRMSE}; 0 is a perfect fit, 1 no better than predicting zero), even though the optimiser converged. Check that --rig is the rig that made this recording, that its channels map to the right quantities and units, and that --from-s/--to-s cover excited data.",
        poor.join(", ")
    ))
}

/// Warns on stderr when `rig` differs from the rig stored in an `.mcap`
/// (its `rig.toml` attachment), key by key. Files without a stored rig,
/// and recordings that do not open (reported by the read itself), pass.
fn warn_rig_differs(path: &Path, rig: &Rig) {
    if path.extension().and_then(|e| e.to_str()) != Some("mcap") {
        return;
    }
    let Ok(rec) = super::recordings::open_recording(path) else {
        return;
    };
    let text = &rec.meta().rig_toml;
    if text.trim().is_empty() {
        return;
    }
    let origin = format!("{} (its stored rig.toml)", path.display());
    let stored = match Rig::parse(text, &origin, &[]) {
        Ok(stored) => stored,
        Err(e) => {
            eprintln!("warning: cannot compare --rig with the rig stored in {origin}: {e}");
            return;
        }
    };
    let diffs = rig_differences(&stored, rig);
    if diffs.is_empty() {
        return;
    }
    const SHOWN: usize = 12;
    // The name line, when there is one, is not a value.
    let values = diffs.iter().filter(|d| !d.starts_with("name: ")).count();
    eprintln!(
        "warning: --rig {} differs from the rig stored in {} (its rig.toml attachment) in {} value(s); check that it describes the rig that made this recording (a fitted rig or --set differs on purpose):",
        rig.origin,
        path.display(),
        values
    );
    for d in diffs.iter().take(SHOWN) {
        eprintln!("  {d}");
    }
    if diffs.len() > SHOWN {
        eprintln!("  ... and {} more", diffs.len() - SHOWN);
    }
}

/// `key: recording X, --rig Y` for each numeric key whose values differ
/// (or that only one of the two has), led by the names when they differ
/// too. A rig renamed, with the same values, does not count: the shipped
/// recording's `thesis-2dof-shaker` is `thesis-2dof-halbach` with its
/// instruments.
fn rig_differences(stored: &Rig, given: &Rig) -> Vec<String> {
    let mut keys = stored.numeric_keys();
    keys.extend(given.numeric_keys());
    keys.sort();
    keys.dedup();
    let show = |v: Option<f64>| v.map_or("absent".into(), sig);
    let mut out = Vec::new();
    for key in keys {
        let (a, b) = (stored.value(&key), given.value(&key));
        let same = match (a, b) {
            (Some(a), Some(b)) => a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()),
            (None, None) => true,
            _ => false,
        };
        if !same {
            out.push(format!("{key}: recording {}, --rig {}", show(a), show(b)));
        }
    }
    if !out.is_empty() && stored.name != given.name {
        out.insert(
            0,
            format!(
                "name: recording \"{}\", --rig \"{}\"",
                stored.name, given.name
            ),
        );
    }
    out
}

/// The source that decodes `path`, a CSV, WAV or CAN log, by its
/// extension.
pub(super) fn file_source(path: &Path, rig: &Rig) -> Result<Box<dyn Source>> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let format = match ext {
        "csv" | "txt" => FileFormat::Csv,
        "wav" => FileFormat::Wav,
        "log" | "candump" => FileFormat::Candump,
        other => bail!(
            "{}: cannot read .{other} files (accepted: .mcap, .csv, .wav, .log)",
            path.display()
        ),
    };
    let spec = super::sources::file_spec(rig, path, format, None);
    Ok(super::sources::build(rig, &spec, &Default::default())?)
}

/// Groups and blocks of any file rigscope reads.
pub(super) fn load(path: &Path, rig: &Rig) -> Result<(Vec<ChannelGroup>, Vec<SampleBlock>)> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if ext == "mcap" {
        let rec = super::recordings::open_recording(path)?
            .read_all()
            .with_context(|| format!("reading {}", path.display()))?;
        return Ok((rec.groups, rec.blocks));
    }
    let source = file_source(path, rig)?;
    let groups = source.groups();
    let memory = MemorySink::new(u64::MAX);
    let held = memory.storage();
    let report = run_pipeline(
        vec![source],
        vec![SinkSpec::lossless("decode", memory)],
        None,
    )?;
    conclude(&report)?;
    let blocks = held.take().blocks;
    Ok((groups, blocks))
}

/// The identification data: the group with the base input, its model
/// outputs, sliced in time (seconds from the group's entry of `starts`,
/// default the first block's first sample) and split at gaps.
fn segments(
    rig: &Rig,
    groups: &[ChannelGroup],
    blocks: &[SampleBlock],
    slice: (Option<f64>, Option<f64>),
    starts: &[Option<i64>],
) -> Result<(Vec<Dataset>, FitChannels)> {
    let plan = FitChannels::find_input(rig, groups)?;
    let t0 = starts.get(plan.group).copied().flatten();
    Ok((plan_segments(&plan, groups, blocks, slice, t0)?, plan))
}

/// `plan`'s data in `blocks`, sliced and split as [`segments`] does.
pub(super) fn plan_segments(
    plan: &FitChannels,
    groups: &[ChannelGroup],
    blocks: &[SampleBlock],
    (from_s, to_s): (Option<f64>, Option<f64>),
    t0: Option<i64>,
) -> Result<Vec<Dataset>> {
    let group = &groups[plan.group];
    let n = group.channels.len();
    let wanted = plan.columns();
    let (mut t, mut cols): (Vec<i64>, Vec<Vec<f64>>) = (Vec::new(), vec![Vec::new(); wanted.len()]);
    for b in blocks.iter().filter(|b| usize::from(b.group) == plan.group) {
        t.extend_from_slice(&b.t_source_ns);
        for row in b.values.chunks_exact(n.max(1)) {
            for (j, c) in wanted.iter().enumerate() {
                cols[j].push(row[*c]);
            }
        }
    }
    if t.len() < 16 {
        bail!(
            "group {} holds {} samples: too few to identify",
            group.name,
            t.len()
        );
    }
    let t0 = t0.unwrap_or(t[0]);
    let lo = from_s.map_or(i64::MIN, |s| t0 + (s * 1e9) as i64);
    let hi = to_s.map_or(i64::MAX, |s| t0 + (s * 1e9) as i64);
    let out = plan.segments(&t, &cols, lo, hi);
    if out.is_empty() {
        bail!("no samples between --from-s and --to-s");
    }
    Ok(out)
}

pub(super) fn table(rig: &Rig, r: &Identification, segments: &[Dataset]) -> Result<String> {
    let mut s = String::new();
    let samples: usize = segments.iter().map(|d| d.samples()).sum();
    let _ = writeln!(
        s,
        "{}: {} samples in {} segment(s) at {:.1} Hz",
        rig.name,
        samples,
        segments.len(),
        segments[0].rate_hz
    );
    let _ = writeln!(
        s,
        "\n{:<24} {:>14} {:>12} {:>28} {:>14}",
        "parameter", "value", "std", "95 % interval", "rig file"
    );
    for (name, p) in &r.parameters {
        if p.identifiable {
            let ci = rigscope::format::interval(p.ci95[0], p.ci95[1], 4);
            let _ = writeln!(
                s,
                "{name:<24} {:>14} {:>12} {ci:>28} {:>14}",
                sig(p.value),
                sig(p.std),
                sig(p.initial)
            );
        } else {
            let _ = writeln!(
                s,
                "{name:<24} {:>14} {:>12} {:>28} {:>14}",
                "not identifiable",
                "-",
                "-",
                sig(p.initial)
            );
        }
    }
    let _ = writeln!(
        s,
        "\nfit: {} iterations, converged: {}",
        r.fit.iterations, r.fit.converged
    );
    for (channel, e) in &r.fit.nrmse {
        let _ = writeln!(s, "  nrmse {channel:<28} {e:.4}");
    }
    let mut fitted = rig.clone();
    for (k, v) in r.overrides() {
        fitted = fitted.with_value(&k, v)?;
    }
    let _ = writeln!(
        s,
        "\nresonances of the harvested power at 1 mm base amplitude:"
    );
    for (label, model) in [
        ("rig file", Model::from_rig(rig)?),
        ("fitted", Model::from_rig(&fitted)?),
    ] {
        let res = frf::resonances(
            &model.ss,
            &InputPattern::Road {
                speed_m_per_s: 20.0 / 3.6,
            },
            0,
            0.001,
            0.5,
            40.0,
        );
        let list: Vec<String> = res
            .iter()
            .map(|x| format!("{:.3} Hz {} W", x.freq_hz, sig(x.power_w)))
            .collect();
        let _ = writeln!(s, "  {label:<9} {}", list.join(", "));
    }
    let _ = writeln!(s, "\nmodes of the fitted model:");
    for (f, z) in r
        .modal
        .natural_frequencies_hz
        .iter()
        .zip(&r.modal.damping_ratios)
    {
        let _ = writeln!(s, "  {f:>8.3} Hz  damping ratio {z:.4}");
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    Ok(s)
}

/// The rig file with each fitted key's value replaced and its interval in
/// a comment, formatting and comments kept.
pub(super) fn write_rig(rig: &Rig, r: &Identification, out: &Path, force: bool) -> Result<()> {
    let mut doc: toml_edit::DocumentMut = rig
        .text
        .parse()
        .with_context(|| format!("re-reading {}", rig.origin))?;
    for ((key, value), (name, p)) in r.overrides().into_iter().zip(&r.parameters) {
        let parts: Vec<&str> = key.split('.').collect();
        let Some((last, tables)) = parts.split_last() else {
            continue;
        };
        let mut item = doc.as_item_mut();
        for t in tables {
            item = &mut item[*t];
        }
        let note = if p.identifiable {
            format!(
                " # fitted by rigscope identify: 95 % interval {}",
                rigscope::format::interval(p.ci95[0], p.ci95[1], 4)
            )
        } else {
            format!(" # {name}: not identifiable from this recording; kept")
        };
        let v = if p.identifiable { value } else { p.initial };
        let mut new = toml_edit::value(v);
        if let Some(val) = new.as_value_mut() {
            val.decor_mut().set_suffix(note);
        }
        item[*last] = new;
    }
    let mut file = super::output::OutputFile::create(out, force)?;
    file.write_all(doc.to_string().as_bytes())?;
    file.finish()?;
    Ok(())
}
