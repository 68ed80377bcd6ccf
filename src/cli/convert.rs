//! `rigscope convert`: recorded files through the same decoders, offline,
//! with a progress bar: WAV (and CSV, candump logs as their decoders land)
//! into MCAP; MCAP into CSV for the tools users already have.

use super::output::OutputFile;
use super::recordings::{McapArgs, conclude, mcap_sink, meta, run_pipeline};
use super::simulate::progress;
use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::acquire::wav::WavDecoder;
use rigscope::pipeline::Source;
use rigscope::pipeline::files::WavSource;
use rigscope::recording::{self, ChannelInfo, Recording};
use rigscope::rig::{FileFormat, Pacing};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope convert shaker.wav --rig rigs/bench.toml --out shaker.mcap
  rigscope convert daq.csv --rig rigs/bench.toml --out daq.mcap
  rigscope convert drive.log --rig rigs/bench.toml --dbc car.dbc --out drive.mcap
  rigscope convert run.mcap --out run.csv            # long: time_ns,channel,value
  rigscope convert run.mcap --out run.csv --wide     # one column per channel
  rigscope convert run.mcap --out run.csv --labels   # DBC value labels, not numbers

Input by extension: .wav (channels by `wav_channel` and `full_scale` in the rig), .csv (a
time column, `time_field` / `time_unit` of the rig's csv source, default the first column in
seconds; channels by `field`) or .log (candump -l; channels by `dbc_signal` or inline `can`)
-> .mcap;
.mcap -> .csv. The rig is needed to decode raw files, not to export recordings.")]
pub struct ConvertArgs {
    /// The file to convert.
    pub input: PathBuf,
    /// Rig file (or built-in name) with the channel mapping, for raw inputs.
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
    /// Override one rig key; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long, value_name = "OUTPUT")]
    pub out: PathBuf,
    /// MCAP to CSV: one column per channel (channels must share a clock).
    #[arg(long)]
    pub wide: bool,
    /// MCAP to CSV: write the label of channels with value labels (DBC
    /// `VAL_`) instead of their numbers.
    #[arg(long)]
    pub labels: bool,
    /// DBC file for a candump log (default: the rig's source `dbc`).
    #[arg(long, value_name = "FILE")]
    pub dbc: Option<PathBuf>,
    #[command(flatten)]
    pub mcap: McapArgs,
}

fn ext(p: &Path) -> &str {
    p.extension().and_then(|e| e.to_str()).unwrap_or("")
}

pub fn run(args: &ConvertArgs) -> Result<bool> {
    match (ext(&args.input), ext(&args.out)) {
        ("mcap", "csv") => mcap_to_csv(args).map(|()| false),
        ("wav", "mcap") => wav_to_mcap(args),
        ("log" | "candump", "mcap") => file_to_mcap(args, FileFormat::Candump),
        ("csv" | "txt", "mcap") => file_to_mcap(args, FileFormat::Csv),
        (i, o) => bail!(
            "convert {} -> {}: accepted: .wav -> .mcap, .mcap -> .csv (got .{i} -> .{o})",
            args.input.display(),
            args.out.display()
        ),
    }
}

fn rig(args: &ConvertArgs) -> Result<rigscope::rig::Rig> {
    let path = args.rig.as_ref().with_context(|| {
        format!(
            "converting {} needs --rig with the channel mapping",
            args.input.display()
        )
    })?;
    super::load_rig(path, &args.set)
}

fn wav_to_mcap(args: &ConvertArgs) -> Result<bool> {
    let rig = rig(args)?;
    let file = std::fs::File::open(&args.input)
        .with_context(|| format!("cannot open {}", args.input.display()))?;
    let decoder = WavDecoder::new(std::io::BufReader::new(file), &rig.channels, "wav")
        .with_context(|| format!("reading {}", args.input.display()))?;
    let frames = decoder.frames();
    let source = WavSource {
        name: "wav".into(),
        decoder,
        pacing: Pacing::Max,
        t0_ns: 0,
    };
    let mut extra = BTreeMap::new();
    extra.insert("converted_from".into(), args.input.display().to_string());
    let sink = mcap_sink(&args.out, &args.mcap, &source.groups(), &meta(&rig, extra))?;
    eprintln!("converting {} frames of {}", frames, args.input.display());
    let report = run_pipeline(vec![Box::new(source)], vec![sink], None)?;
    conclude(&report)
}

/// A raw file decoded as the rig's file source of that format would be
/// (its delimiter, time column and unit, DBC), or with the defaults; for
/// candump logs `--dbc` (else any `dbc` of the rig's sources) decodes.
fn file_to_mcap(args: &ConvertArgs, format: FileFormat) -> Result<bool> {
    let rig = rig(args)?;
    let spec = super::sources::file_spec(&rig, &args.input, format, args.dbc.clone());
    let source = super::sources::build(&rig, &spec, &Default::default())?;
    let mut extra = BTreeMap::new();
    extra.insert("converted_from".into(), args.input.display().to_string());
    let sink = mcap_sink(&args.out, &args.mcap, &source.groups(), &meta(&rig, extra))?;
    eprintln!("converting {}", args.input.display());
    let report = run_pipeline(vec![source], vec![sink], None)?;
    conclude(&report)
}

fn mcap_to_csv(args: &ConvertArgs) -> Result<()> {
    let bytes = std::fs::read(&args.input)
        .with_context(|| format!("cannot read {}", args.input.display()))?;
    let rec = recording::read_recording(&bytes)
        .with_context(|| format!("{} is not a readable recording", args.input.display()))?;
    let mut out = OutputFile::create(&args.out, args.mcap.force)?;
    let rows: u64 = rec.blocks.iter().map(|b| b.rows() as u64).sum();
    let bar = progress(rows, "exporting");
    if args.wide {
        write_wide(&rec, &mut out, &bar, &args.input, args.labels)?;
    } else {
        write_long(&rec, &mut out, &bar, args.labels)?;
    }
    bar.finish_and_clear();
    out.finish()?;
    eprintln!(
        "wrote {} rows of {} to {}",
        rows,
        args.input.display(),
        args.out.display()
    );
    Ok(())
}

/// A value for a CSV cell: with `labels`, the channel's label for it (quoted
/// when it needs to be), else the number.
fn cell(ch: &ChannelInfo, v: f64, labels: bool) -> String {
    let label = labels
        .then(|| ch.labels.as_ref()?.get(&v.to_string()))
        .flatten();
    match label {
        Some(l) if l.contains([',', '"', '\n', '\r']) => format!("\"{}\"", l.replace('"', "\"\"")),
        Some(l) => l.clone(),
        None => v.to_string(),
    }
}

fn write_long(
    rec: &Recording,
    out: &mut OutputFile,
    bar: &indicatif::ProgressBar,
    labels: bool,
) -> Result<()> {
    out.write_all(b"time_ns,channel,value\n")?;
    let mut text = String::new();
    for b in &rec.blocks {
        let g = &rec.groups[usize::from(b.group)];
        let n = g.channels.len();
        text.clear();
        for (k, t) in b.t_source_ns.iter().enumerate() {
            for (c, ch) in g.channels.iter().enumerate() {
                let v = cell(ch, b.values[k * n + c], labels);
                let _ = writeln!(text, "{t},{}/{},{v}", g.name, ch.name);
            }
        }
        out.write_all(text.as_bytes())?;
        bar.inc(b.rows() as u64);
    }
    Ok(())
}

fn write_wide(
    rec: &Recording,
    out: &mut OutputFile,
    bar: &indicatif::ProgressBar,
    input: &Path,
    labels: bool,
) -> Result<()> {
    if rec.groups.len() != 1 {
        let names: Vec<&str> = rec.groups.iter().map(|g| g.name.as_str()).collect();
        bail!(
            "{} has {} channel groups with their own clocks ({}); --wide needs one shared clock: use the long format",
            input.display(),
            names.len(),
            names.join(", ")
        );
    }
    let g = &rec.groups[0];
    let mut header = String::from("time_ns");
    for ch in &g.channels {
        let _ = write!(header, ",{}", ch.name);
    }
    header.push('\n');
    out.write_all(header.as_bytes())?;
    let n = g.channels.len();
    let mut text = String::new();
    for b in &rec.blocks {
        text.clear();
        for (k, t) in b.t_source_ns.iter().enumerate() {
            let _ = write!(text, "{t}");
            for (ch, v) in g.channels.iter().zip(&b.values[k * n..(k + 1) * n]) {
                let _ = write!(text, ",{}", cell(ch, *v, labels));
            }
            text.push('\n');
        }
        out.write_all(text.as_bytes())?;
        bar.inc(b.rows() as u64);
    }
    Ok(())
}
