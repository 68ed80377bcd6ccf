//! `rigscope report`: the test report of one or more recordings of a rig:
//! segments found, dwells reduced, damper loops, harvested power, load
//! curve, data quality and (with `--fit`) the identification with its
//! diagnostics, as a self-contained HTML file or as JSON. Reads each
//! recording through the streaming reader, keeping only the fit group's
//! columns; the numbers come from `rigscope::analysis`.

use super::RigArgs;
use super::identify::dotted_key;
use super::output::OutputFile;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use rigscope::analysis::quality::QualityScan;
use rigscope::analysis::report::{self, FitInput, RecordingInput};
use rigscope::analysis::{ChannelQuality, band, html};
use rigscope::identify::{self, Dataset, FitChannels, Options};
use rigscope::model::{Model, frf};
use rigscope::recording::{EventKind, Item, SampleBlock, Window};
use rigscope::rig::Rig;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The rig key of the harvester's load.
const LOAD_KEY: &str = "harvester.load_resistance_ohm";

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope report recordings/stepped-sine.mcap \\
      --rig recordings/thesis-2dof-lab.toml --out report.html
  rigscope report recordings/load-*.mcap \\
      --rig recordings/thesis-2dof-lab.toml --format json
  rigscope report recordings/load-10ohm.mcap \\
      --rig recordings/thesis-2dof-lab.toml --fit bl_tm,c2_ns_per_m \\
      --out fit-report.html
  rigscope report recordings/hammer.csv \\
      --rig rigs/thesis-2dof-hammer.toml --out hammer-report.html

Each recording's test segments (sine dwells and stepped-sine steps, sweeps, random, road,
impacts) are found from its base channel. Every dwell is reduced over its second half (past
the transient): FRF points of every channel over the base displacement with their standard
deviation, the harvester's force-displacement loop and c_eq, the mean harvested power across
the load of the recording's own stored rig, and the efficiency where the shaker force
(quantity base_force) is recorded. Dwells at one frequency and amplitude across recordings at
three or more loads give the load curve. Sweeps, random and road segments give H1 with
coherence over the base displacement (masked below coherence 0.9). Each recording's model FRF
uses the --rig with that recording's stored load. --fit identifies the rig from the first
recording (at its own load) and adds the residual diagnostics (Ljung-Box p, correlograms with
99 % bands) and the fitted model's FRF with its 95 % band from the parameter covariance. JSON
quality and segment keys name the channel, prefixed by the file when there are several
recordings. A recording with a hammer force (quantity impact_force, or a lone force) and no
base motion is an impact test: one segment of kind impact with H1 of each response over the
hammer force (per newton, key frf_over), averaged over the hits, its resonances and loss factors
(as identify --modal) and the model FRF of a hit on the top mass; it has no base-driven fit.")]
pub struct ReportArgs {
    /// Recordings (.mcap, or .csv, .wav, .log through the rig's mapping).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Identify these rig keys (comma separated; `default` for identify's
    /// defaults) from the first recording and add the fit diagnostics.
    #[arg(long, value_name = "KEYS", value_delimiter = ',')]
    pub fit: Vec<String>,
    /// Output file (default: report.html for html, standard output for json).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Html)]
    pub format: Format,
    /// Overwrite the output file if it exists.
    #[arg(long)]
    pub force: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Html,
    Json,
}

/// One recording as read: its datasets (split at gaps), the recorded
/// names of the input and outputs, the stored rig's load and the quality.
struct Read {
    datasets: Vec<Dataset>,
    input_name: String,
    output_names: Vec<String>,
    /// (recorded name, quantity, harvester) of each output.
    channels: Vec<(String, String, usize)>,
    load_ohm: Option<f64>,
    /// The rig with this recording's own load (`--rig` otherwise).
    rig: Rig,
    quality: BTreeMap<String, ChannelQuality>,
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let out = match (&args.out, args.format) {
        (None, Format::Json) => None,
        (out, _) => Some(out.clone().unwrap_or_else(|| PathBuf::from("report.html"))),
    };
    // Refused before any work, as every other output of rigscope.
    if let Some(out) = out.as_ref().filter(|o| o.exists() && !args.force) {
        bail!(
            "{} already exists; pass --force to overwrite it",
            out.display()
        );
    }
    let rig = args.rig.load()?;
    rig.model_for("report")?;
    Model::from_rig_finite(&rig)?;
    if super::report_impact::applies(&args.files[0], &rig)
        .with_context(|| format!("{}", args.files[0].display()))?
    {
        let report = super::report_impact::build(args, &rig)?;
        return write(&report, args, out);
    }
    let mut read = Vec::new();
    for f in &args.files {
        read.push(read_recording(f, &rig).with_context(|| format!("{}", f.display()))?);
    }
    let inputs: Vec<RecordingInput> = args
        .files
        .iter()
        .zip(&read)
        .map(|(f, r)| RecordingInput {
            file: f.display().to_string(),
            rig_name: rig.name.clone(),
            data: r
                .datasets
                .iter()
                .max_by_key(|d| d.samples())
                .expect("read_recording returns at least one dataset"),
            output_names: r.output_names.clone(),
            input_name: r.input_name.clone(),
            load_ohm: r.load_ohm,
            quality: r.quality.clone(),
        })
        .collect();
    let fitted = if args.fit.is_empty() {
        None
    } else {
        Some(fit(&args.fit, &read[0], &args.files[0])?)
    };
    let fit_input = fitted.as_ref().map(|(result, predictions)| FitInput {
        result,
        segments: &read[0].datasets,
        predictions,
        output_names: &read[0].output_names,
    });
    let mut report = report::build(&inputs, fit_input).context("analysing the recordings")?;
    let rigs: Vec<(String, &Rig)> = inputs
        .iter()
        .zip(&read)
        .map(|(i, r)| (i.file.clone(), &r.rig))
        .collect();
    model_curves(
        &rig,
        &rigs,
        &mut report,
        &read[0].channels,
        fitted.as_ref().map(|f| &f.0),
    )?;
    write(&report, args, out)
}

/// The report as the format asks, to `out` or standard output; an
/// error when it holds no segment (nothing to report).
fn write(report: &report::Report, args: &ReportArgs, out: Option<PathBuf>) -> Result<()> {
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if report.segments.is_empty() {
        bail!(
            "no test segment found in {} recording(s): nothing to report",
            args.files.len()
        );
    }
    let text = match args.format {
        Format::Json => serde_json::to_string_pretty(report)? + "\n",
        Format::Html => html::render(report),
    };
    match out {
        None => print!("{text}"),
        Some(out) => {
            let mut file = OutputFile::create(&out, args.force)?;
            file.write_all(text.as_bytes())?;
            file.finish()?;
            eprintln!(
                "wrote {} ({} segments, {} bytes)",
                out.display(),
                report.segments.len(),
                text.len()
            );
        }
    }
    Ok(())
}

/// The model FRF of the rig, of each recording's rig (its own load) and
/// of the fitted rig with its 95 % band, over the dwells' and sweeps'
/// frequencies, for the figures.
fn model_curves(
    rig: &Rig,
    rigs: &[(String, &Rig)],
    report: &mut report::Report,
    channels: &[(String, String, usize)],
    fitted: Option<&identify::Identification>,
) -> Result<()> {
    // Dwell frequencies, sweep ends and coherent H1 bins.
    let freqs: Vec<f64> = report
        .segments
        .iter()
        .flat_map(|s| {
            let (a, b) = s.sweep_hz.unwrap_or((f64::NAN, f64::NAN));
            let h1 = s.h1.values().flat_map(|c| {
                let bins = c.freq_hz.iter().zip(&c.magnitude);
                bins.filter_map(|(f, m)| m.map(|_| *f))
            });
            s.freq_hz.into_iter().chain([a, b]).chain(h1)
        })
        .filter(|f| f.is_finite() && *f > 0.0)
        .collect();
    let freqs = freqs.into_iter();
    let (lo, hi) = freqs.fold((f64::INFINITY, 0.0f64), |(l, h), f| (l.min(f), h.max(f)));
    if !lo.is_finite() {
        return Ok(());
    }
    let grid = frf::log_grid(lo / 1.5, hi * 1.5, 200);
    report.model_frf = report::model_frf(&Model::from_rig_finite(rig)?.ss, channels, &grid);
    for (file, r) in rigs {
        let ss = Model::from_rig_finite(r)
            .with_context(|| format!("the rig of {file}"))?
            .ss;
        report
            .recording_model_frf
            .insert(file.clone(), report::model_frf(&ss, channels, &grid));
    }
    if let Some(f) = fitted {
        let base = rigs.first().map_or(rig, |r| r.1);
        let (keys, values): (Vec<String>, Vec<f64>) = f.overrides().into_iter().unzip();
        let sd_log: Vec<f64> = f.parameters.iter().map(|(_, p)| p.std / p.value).collect();
        let fitted = band::Fitted {
            keys: &keys,
            values: &values,
            sd_log: &sd_log,
            correlation: &f.correlation,
        };
        match band::fitted_frf_band(base, &fitted, channels, &grid) {
            Ok(band) => {
                report.fitted_frf = band
                    .iter()
                    .map(|(ch, pts)| {
                        let pts = pts.iter().map(|p| [p.freq_hz, p.magnitude]);
                        (ch.clone(), pts.collect())
                    })
                    .collect();
                report.fitted_frf_band = band;
            }
            Err(e) => {
                // An unidentifiable parameter has no finite std: draw the
                // fitted model without its band, and say why.
                let e = anyhow::Error::new(e);
                report
                    .warnings
                    .push(format!("no 95 % band on the fitted FRF: {e:#}"));
                let mut fitted_rig = base.clone();
                for (k, v) in keys.iter().zip(&values) {
                    fitted_rig = fitted_rig.with_value(k, *v)?;
                }
                let ss = Model::from_rig_finite(&fitted_rig)?.ss;
                report.fitted_frf = report::model_frf(&ss, channels, &grid);
            }
        }
    }
    Ok(())
}

/// Identify from the first recording, with its own load.
fn fit(
    keys: &[String],
    r: &Read,
    file: &Path,
) -> Result<(identify::Identification, Vec<identify::SegmentPrediction>)> {
    let rig = &r.rig;
    let mut options = Options::default();
    if keys != ["default"] {
        options.keys = keys
            .iter()
            .map(|k| dotted_key(rig, k))
            .collect::<Result<_>>()?;
    }
    let result = identify::identify(rig, &r.datasets, &options)
        .with_context(|| format!("identifying {} from {}", rig.name, file.display()))?;
    let predictions = identify::predict(rig, &r.datasets, &result.warm)
        .with_context(|| format!("predicting {} with the fitted values", file.display()))?;
    Ok((result, predictions))
}

/// Stream one recording: the fit group's wanted columns, their quality
/// and the group's drops; the load from the recording's stored rig.
fn read_recording(path: &Path, rig: &Rig) -> Result<Read> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let (groups, plan, cols, drops, stored);
    if ext == "mcap" {
        let rec = super::recordings::open_recording(path)?;
        groups = rec.groups().to_vec();
        stored = Some(rec.meta().rig_toml.clone()).filter(|t| !t.trim().is_empty());
        plan = FitChannels::find(rig, &groups)?;
        let mut acc = Columns::new(
            plan.group,
            groups[plan.group].channels.len(),
            plan.columns(),
        );
        let mut dropped = 0;
        for item in rec.read(Window::default()) {
            match item.with_context(|| format!("reading {}", path.display()))? {
                Item::Block(b) => acc.push(&b),
                Item::Event(e)
                    if e.kind == EventKind::Drop
                        && e.group.map(usize::from) == Some(plan.group) =>
                {
                    dropped += e.count
                }
                _ => {}
            }
        }
        (cols, drops) = (acc, dropped);
    } else {
        let blocks: Vec<SampleBlock>;
        (groups, blocks) = super::identify::load(path, rig)?;
        plan = FitChannels::find(rig, &groups)?;
        let mut acc = Columns::new(
            plan.group,
            groups[plan.group].channels.len(),
            plan.columns(),
        );
        blocks.iter().for_each(|b| acc.push(b));
        (cols, drops, stored) = (acc, 0, None);
    }
    let group = &groups[plan.group];
    let names: Vec<String> = plan
        .columns()
        .iter()
        .map(|&c| group.channels[c].name.clone())
        .collect();
    let Columns { t, cols, .. } = cols;
    if t.len() < 16 {
        bail!(
            "group {} holds {} samples: too few for a report",
            group.name,
            t.len()
        );
    }
    let datasets = plan.segments(&t, &cols, i64::MIN, i64::MAX);
    let rate_hz = datasets.first().map(|d| d.rate_hz).context("no samples")?;
    let quality = names
        .iter()
        .zip(&cols)
        .map(|(n, c)| {
            let mut scan = QualityScan::new(rate_hz);
            for (t, v) in t.iter().zip(c) {
                scan.push(*t, *v);
            }
            (n.clone(), scan.finish(drops))
        })
        .collect();
    let load_ohm = match stored {
        Some(text) => Rig::parse(&text, &format!("{} (stored rig)", path.display()), &[])
            .with_context(|| format!("the rig stored in {}", path.display()))?
            .load_resistance_ohm(),
        None => rig.load_resistance_ohm(),
    };
    // The physics of --rig, the load this recording was made at.
    let own_rig = match load_ohm {
        Some(load) if Some(load) != rig.load_resistance_ohm() => rig
            .with_value(LOAD_KEY, load)
            .with_context(|| format!("--rig with the load of {} ({load} ohm)", path.display()))?,
        _ => rig.clone(),
    };
    Ok(Read {
        datasets,
        input_name: names[0].clone(),
        output_names: names[1..].to_vec(),
        channels: plan
            .outputs
            .iter()
            .map(|o| {
                (
                    group.channels[o.column].name.clone(),
                    o.quantity.clone(),
                    o.harvester,
                )
            })
            .collect(),
        load_ohm,
        rig: own_rig,
        quality,
    })
}

/// The times and the wanted columns of one group, gathered block by block.
struct Columns {
    group: usize,
    width: usize,
    wanted: Vec<usize>,
    t: Vec<i64>,
    cols: Vec<Vec<f64>>,
}

impl Columns {
    fn new(group: usize, width: usize, wanted: Vec<usize>) -> Columns {
        let cols = vec![Vec::new(); wanted.len()];
        Columns {
            group,
            width: width.max(1),
            wanted,
            t: Vec::new(),
            cols,
        }
    }

    fn push(&mut self, b: &SampleBlock) {
        if usize::from(b.group) != self.group {
            return;
        }
        self.t.extend_from_slice(&b.t_source_ns);
        for row in b.values.chunks_exact(self.width) {
            for (j, c) in self.wanted.iter().enumerate() {
                self.cols[j].push(row[*c]);
            }
        }
    }
}
