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
use rigscope::pipeline::{Finishing, SinkPolicy, SinkSpec};
use rigscope::recording::{
    ChannelGroup, Event, Item, RecordingError, SampleBlock, SampleSink, Window,
};
use rigscope::rig::{FileFormat, Rig};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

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

The input is the base motion channel (quantity base_displacement, else base_acceleration,
integrated inside the model); the outputs are every channel of the same clock the model
predicts (voltage, current, force, relative_displacement, relative_velocity, top_/bottom_
displacement and acceleration), each weighted by its own noise level. Defaults fit bl_tm,
c1_ns_per_m, c2_ns_per_m, k1_n_per_m and k2_n_per_m; --fit takes any numeric rig keys.

--modal is the impact-hammer test instead (thesis Fig 3.6-3.7): no fit, no model; the hammer
force (quantity impact_force, else force, or --input) in, every acceleration channel of its
clock (or --output) out; H1 and coherence averaged over the hits, and per resonance its natural
frequency, half-power loss factor (eq 3.9) and damping ratio.")]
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
    /// Overwrite an existing --write-rig file (and the view's .rrd).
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
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Table,
    Json,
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
    let (groups, blocks, t0) = match load_slice(&args.file, &rig, args.from_s, args.to_s)? {
        Some(slice) => slice,
        None => {
            let (groups, blocks) = load(&args.file, &rig)?;
            (groups, blocks, None)
        }
    };
    let (segments, plan) = segments(&rig, &groups, &blocks, (args.from_s, args.to_s), t0)
        .with_context(|| format!("{}", args.file.display()))?;
    let mut options = Options::default();
    if !args.fit.is_empty() {
        options.keys = args
            .fit
            .iter()
            .map(|k| dotted_key(&rig, k))
            .collect::<Result<_>>()?;
    }
    let mut result = identify::identify(&rig, &segments, &options)
        .with_context(|| format!("identifying {} from {}", rig.name, args.file.display()))?;
    plan.name_results(&Model::from_rig(&rig)?.ss, &mut result);
    match args.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&result)?),
        Format::Table => print!("{}", table(&rig, &result, &segments)?),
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

/// Groups and blocks of any file rigscope reads.
pub(super) fn load(path: &Path, rig: &Rig) -> Result<(Vec<ChannelGroup>, Vec<SampleBlock>)> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if ext == "mcap" {
        let rec = super::recordings::open_recording(path)?
            .read_all()
            .with_context(|| format!("reading {}", path.display()))?;
        return Ok((rec.groups, rec.blocks));
    }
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
    let source = super::sources::build(rig, &spec, &Default::default())?;
    let groups = source.groups();
    let collected = Arc::new(Mutex::new(Vec::new()));
    let sink = Finishing {
        sink: Collect(collected.clone()),
        finish: Box::new(|_| Ok("decoded".into())),
    };
    let report = run_pipeline(
        vec![source],
        vec![SinkSpec {
            name: "decode".into(),
            policy: SinkPolicy::Lossless,
            sink: Box::new(sink),
        }],
        None,
    )?;
    conclude(&report)?;
    let blocks = std::mem::take(&mut *collected.lock().unwrap_or_else(|e| e.into_inner()));
    Ok((groups, blocks))
}

/// Groups, blocks and the time a slice counts from.
type Loaded = (Vec<ChannelGroup>, Vec<SampleBlock>, Option<i64>);

/// For an `.mcap` and a `--from-s`/`--to-s` slice: the groups and only the
/// fit group's blocks that can hold the slice (the reader seeks to them by
/// the chunk index), with the group's first sample time the slice counts
/// from. `None` for other files or without a slice.
fn load_slice(
    path: &Path,
    rig: &Rig,
    from_s: Option<f64>,
    to_s: Option<f64>,
) -> Result<Option<Loaded>> {
    let mcap = path.extension().and_then(|e| e.to_str()) == Some("mcap");
    if !mcap || (from_s.is_none() && to_s.is_none()) {
        return Ok(None);
    }
    let mut rec = super::recordings::open_recording(path)?;
    let groups = rec.groups().to_vec();
    let group = FitChannels::find(rig, &groups)?.group as u16;
    let reading = || format!("reading {}", path.display());
    let Some(t0) = rec.first_sample_ns(Some(group)).with_context(reading)? else {
        return Ok(Some((groups, Vec::new(), None)));
    };
    let window = Window {
        from_ns: from_s.map(|s| t0 + (s * 1e9) as i64),
        to_ns: to_s.map(|s| t0 + (s * 1e9) as i64),
    };
    let mut blocks = Vec::new();
    for item in rec.read(window) {
        if let Item::Block(b) = item.with_context(reading)?
            && b.group == group
        {
            blocks.push(b);
        }
    }
    Ok(Some((groups, blocks, Some(t0))))
}

struct Collect(Arc<Mutex<Vec<SampleBlock>>>);

impl SampleSink for Collect {
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(block.clone());
        Ok(())
    }
    fn write_event(&mut self, _event: &Event) -> Result<(), RecordingError> {
        Ok(())
    }
}

/// The identification data: the group with the base input, its model
/// outputs, sliced in time (seconds from `t0`, default the first block's
/// first sample) and split at gaps.
fn segments(
    rig: &Rig,
    groups: &[ChannelGroup],
    blocks: &[SampleBlock],
    (from_s, to_s): (Option<f64>, Option<f64>),
    t0: Option<i64>,
) -> Result<(Vec<Dataset>, FitChannels)> {
    let plan = FitChannels::find(rig, groups)?;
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
    Ok((out, plan))
}

fn table(rig: &Rig, r: &Identification, segments: &[Dataset]) -> Result<String> {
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
            let ci = format!("[{}, {}]", sig(p.ci95[0]), sig(p.ci95[1]));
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
fn write_rig(rig: &Rig, r: &Identification, out: &Path, force: bool) -> Result<()> {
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
                " # fitted by rigscope identify: 95 % interval [{}, {}]",
                sig(p.ci95[0]),
                sig(p.ci95[1])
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
