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
use rigscope::recording::{self, ChannelGroup, SampleBlock};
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
    let stream = args.input.display().to_string();
    let decoder = WavDecoder::open(std::io::BufReader::new(file), &stream, &rig.channels, "wav")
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
    // Streamed a chunk at a time: memory does not grow with the recording.
    let file = std::fs::File::open(&args.input)
        .with_context(|| format!("cannot read {}", args.input.display()))?;
    let rec = recording::RecordingReader::open(file)
        .with_context(|| format!("{} is not a readable recording", args.input.display()))?;
    let groups = rec.groups().to_vec();
    let mut out = OutputFile::create(&args.out, args.mcap.force)?;
    // The writer's totals give the bar its length (0 for older files).
    let total: u64 = rec
        .metadata()
        .get(recording::META_STATS)
        .and_then(recording::Totals::from_metadata)
        .map_or(0, |t| t.groups.iter().map(|g| g.rows).sum());
    let bar = progress(total, "exporting");
    let blocks = rec
        .read(recording::Window::default())
        .filter_map(|item| match item {
            Ok(recording::Item::Block(b)) => Some(Ok(b)),
            Ok(recording::Item::Event(_)) => None,
            Err(e) => Some(Err(e)),
        });
    let mut blocks = blocks.map(|b| b.with_context(|| format!("reading {}", args.input.display())));
    let rows = if args.wide {
        write_wide(&groups, &mut blocks, &mut out, &bar, &args.input)?
    } else {
        write_long(&groups, &mut blocks, &mut out, &bar)?
    };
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

fn write_long(
    groups: &[ChannelGroup],
    blocks: &mut dyn Iterator<Item = Result<SampleBlock>>,
    out: &mut OutputFile,
    bar: &indicatif::ProgressBar,
) -> Result<u64> {
    out.write_all(b"time_ns,channel,value\n")?;
    let mut text = String::new();
    let mut rows = 0u64;
    for b in blocks {
        let b = b?;
        let g = &groups[usize::from(b.group)];
        let n = g.channels.len();
        text.clear();
        for (k, t) in b.t_source_ns.iter().enumerate() {
            for (c, ch) in g.channels.iter().enumerate() {
                let _ = writeln!(text, "{t},{}/{},{}", g.name, ch.name, b.values[k * n + c]);
            }
        }
        out.write_all(text.as_bytes())?;
        bar.inc(b.rows() as u64);
        rows += b.rows() as u64;
    }
    Ok(rows)
}

fn write_wide(
    groups: &[ChannelGroup],
    blocks: &mut dyn Iterator<Item = Result<SampleBlock>>,
    out: &mut OutputFile,
    bar: &indicatif::ProgressBar,
    input: &Path,
) -> Result<u64> {
    if groups.len() != 1 {
        let names: Vec<&str> = groups.iter().map(|g| g.name.as_str()).collect();
        bail!(
            "{} has {} channel groups with their own clocks ({}); --wide needs one shared clock: use the long format",
            input.display(),
            names.len(),
            names.join(", ")
        );
    }
    let g = &groups[0];
    let mut header = String::from("time_ns");
    for ch in &g.channels {
        let _ = write!(header, ",{}", ch.name);
    }
    header.push('\n');
    out.write_all(header.as_bytes())?;
    let n = g.channels.len();
    let mut text = String::new();
    let mut rows = 0u64;
    for b in blocks {
        let b = b?;
        text.clear();
        for (k, t) in b.t_source_ns.iter().enumerate() {
            let _ = write!(text, "{t}");
            for v in &b.values[k * n..(k + 1) * n] {
                let _ = write!(text, ",{v}");
            }
            text.push('\n');
        }
        out.write_all(text.as_bytes())?;
        bar.inc(b.rows() as u64);
        rows += b.rows() as u64;
    }
    Ok(rows)
}
