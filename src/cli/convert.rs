//! `rigscope convert`: recorded files through the same decoders, offline,
//! with a progress bar: WAV (and CSV, candump logs as their decoders land)
//! into MCAP; MCAP into CSV for the tools users already have.

use super::output::OutputFile;
use super::recordings::{McapArgs, conclude_inputs, mcap_sink, meta, run_pipeline};
use super::simulate::progress;
use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::acquire::wav::WavDecoder;
use rigscope::pipeline::files::WavSource;
use rigscope::pipeline::{PipelineReport, Sink, SinkSpec, Source};
use rigscope::recording::{self, ChannelGroup, ChannelInfo, Event, RecordingError, SampleBlock};
use rigscope::recording::{AnySink, SinkError};
use rigscope::rig::{FileFormat, Pacing};
use rigscope::session::InputNote;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope convert recordings/shaker.wav --rig rigs/thesis-2dof-wav.toml \\
      --out shaker.mcap
  rigscope convert recordings/daq.csv --rig rigs/thesis-2dof-bench.toml \\
      --out daq.mcap
  rigscope convert recordings/can-logger.log --rig rigs/can-logger.toml \\
      --dbc recordings/can-logger.dbc --out bus.mcap
  rigscope convert daq.mcap --out daq.csv   # long: time_ns,channel,value
  rigscope convert daq.mcap --out wide.csv --wide   # a column per channel
  rigscope convert bus.mcap --out bus.csv --labels  # DBC value labels

Input by extension: .wav (channels by `wav_channel` and `full_scale` in the
rig), .csv (a time column, `time_field` / `time_unit` of the rig's csv
source, default the first column in seconds; channels by `field`) or a CAN
log (.log candump -l or console output, .asc Vector ASC, .blf Vector BLF,
.trc PCAN-View TRC, python-can CSV; channels by `dbc_signal` or inline
`can`) -> .mcap; any other input is recognised from its content; .mcap ->
.csv. The rig is needed to decode raw files, not to export recordings.")]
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
        ("csv", "mcap") => file_to_mcap(args, csv_kind(&args.input)),
        // CAN logs by extension; anything else by its content.
        ("asc", "mcap") => file_to_mcap(args, FileFormat::Asc),
        ("blf", "mcap") => file_to_mcap(args, FileFormat::Blf),
        ("trc", "mcap") => file_to_mcap(args, FileFormat::Trc),
        (_, "mcap") => file_to_mcap(args, FileFormat::Auto),
        (i, o) => bail!(
            "convert {} -> {}: accepted: .wav -> .mcap, .mcap -> .csv (got .{i} -> .{o})",
            args.input.display(),
            args.out.display()
        ),
    }
}

/// A `.csv` is a plain CSV unless its content is python-can's CSV log.
fn csv_kind(input: &Path) -> FileFormat {
    use std::io::Read as _;
    let mut head = Vec::new();
    let read = std::fs::File::open(input).and_then(|f| {
        f.take(rigscope::acquire::detect::HEAD_BYTES as u64)
            .read_to_end(&mut head)
    });
    match read.ok().and(rigscope::acquire::detect::detect(&head).ok()) {
        Some(d) if d.format == FileFormat::PythonCanCsv => FileFormat::PythonCanCsv,
        _ => FileFormat::Csv,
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
    let sink = conversion_sink(mcap_sink(
        &args.out,
        &args.mcap,
        &source.groups(),
        &meta(&rig, extra),
    )?);
    eprintln!("converting {} frames of {}", frames, args.input.display());
    let report = run_pipeline(vec![Box::new(source)], vec![sink], None)?;
    let note = InputNote::converted("wav", &args.input, FileFormat::Wav);
    conclude_conversion(report, &args.out, &[note])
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
    let sink = conversion_sink(mcap_sink(
        &args.out,
        &args.mcap,
        &source.groups(),
        &meta(&rig, extra),
    )?);
    eprintln!("converting {}", args.input.display());
    let report = run_pipeline(vec![source], vec![sink], None)?;
    let note = InputNote::converted(&spec.name, &args.input, format);
    conclude_conversion(report, &args.out, &[note])
}

/// Never silent: a conversion that decodes nothing, or mostly garbage,
/// fails (exit 1) and leaves no output behind, neither the finished file
/// nor its `.partial`: the input is still there, there is nothing to
/// `recover` (that is for recordings a crash cut short).
fn conclude_conversion(
    mut report: PipelineReport,
    out: &Path,
    notes: &[InputNote],
) -> Result<bool> {
    let result = conclude_inputs(&mut report, notes);
    if result.is_err() {
        // A failed write never renamed its partial file into place (see
        // `Converted`): `out` is then not ours to remove.
        if !report.failed() {
            let _ = std::fs::remove_file(out);
        }
        let _ = std::fs::remove_file(recording::partial_path(out));
        return result
            .with_context(|| format!("nothing converted ({} not written)", out.display()));
    }
    result
}

/// The MCAP sink of a conversion: once a write fails, the file is not
/// finished (no truncated output renamed into place), and the error is the
/// write's own, without a recording's "the partial file is kept, `rigscope
/// recover` can rebuild it": a conversion is run again instead.
struct Converted {
    inner: Box<dyn AnySink + Send>,
    failed: bool,
}

fn conversion_sink(spec: SinkSpec) -> SinkSpec {
    SinkSpec {
        sink: Box::new(Converted {
            inner: spec.sink,
            failed: false,
        }),
        ..spec
    }
}

/// A recording's file error, without its partial-file note.
fn unwrap_file(e: RecordingError) -> RecordingError {
    match e {
        RecordingError::File { source, .. } => *source,
        e => e,
    }
}

impl Converted {
    fn check(&mut self, r: Result<(), SinkError>) -> Result<(), SinkError> {
        self.failed |= r.is_err();
        r.map_err(|e| e.map(unwrap_file))
    }
}

impl Sink for Converted {
    type Error = SinkError;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), SinkError> {
        let r = self.inner.write_block(block);
        self.check(r)
    }

    fn write_event(&mut self, event: &Event) -> Result<(), SinkError> {
        let r = self.inner.write_event(event);
        self.check(r)
    }

    fn finish(self: Box<Self>) -> Result<String, SinkError> {
        if self.failed {
            return Err(SinkError::new(RecordingError::Write(
                std::io::Error::other("conversion abandoned after a failed write"),
            )));
        }
        self.inner.finish().map_err(|e| e.map(unwrap_file))
    }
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
        write_wide(
            &groups,
            &mut blocks,
            &mut out,
            &bar,
            &args.input,
            args.labels,
        )?
    } else {
        write_long(&groups, &mut blocks, &mut out, &bar, args.labels)?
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

/// A value for a CSV cell: with `labels`, the channel's label for it (quoted
/// when it needs to be), else the number.
fn cell(ch: &ChannelInfo, v: f64, labels: bool) -> String {
    let label = labels
        .then(|| ch.labels.as_ref()?.get(&v.to_string()))
        .flatten();
    match label {
        Some(l) => csv_field(l).into_owned(),
        None => v.to_string(),
    }
}

use rigscope::format::csv_field;

fn write_long(
    groups: &[ChannelGroup],
    blocks: &mut dyn Iterator<Item = Result<SampleBlock>>,
    out: &mut OutputFile,
    bar: &indicatif::ProgressBar,
    labels: bool,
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
                let v = cell(ch, b.values[k * n + c], labels);
                let name = format!("{}/{}", g.name, ch.name);
                let _ = writeln!(text, "{t},{},{v}", csv_field(&name));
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
    labels: bool,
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
        let _ = write!(header, ",{}", csv_field(&ch.name));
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
            for (ch, v) in g.channels.iter().zip(&b.values[k * n..(k + 1) * n]) {
                let _ = write!(text, ",{}", cell(ch, *v, labels));
            }
            text.push('\n');
        }
        out.write_all(text.as_bytes())?;
        bar.inc(b.rows() as u64);
        rows += b.rows() as u64;
    }
    Ok(rows)
}
