//! `info` and `recover`: what a recording file holds, and rebuilding one
//! that was cut short or damaged. The summary and the rebuild themselves
//! are in `rigscope::recording`; this module only opens the files and
//! words the result, including what to run when the file is not a
//! recording at all. It must not decode samples itself.

use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::recording::{self, RecordingError};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope info recordings/shaker-table-3-1.mcap
  rigscope info recordings/shaker-table-3-1.mcap --json | jq .groups")]
pub struct InfoArgs {
    pub file: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn info(args: &InfoArgs) -> Result<()> {
    let file = std::fs::File::open(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let info = recording::recording_info_from(file).map_err(|e| info_error(&args.file, e))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        println!("file:      {}", args.file.display());
        println!("{}", info.to_string().trim_end());
    }
    Ok(())
}

/// Why `info` cannot summarise `path`, and what to run instead: a file
/// that is not MCAP at all (bad magic at offset 0) is named by its format
/// and sent to `convert` (`recover` cannot read it either); a damaged
/// recording is sent to `recover`.
fn info_error(path: &Path, e: RecordingError) -> anyhow::Error {
    let shown = path.display();
    if !matches!(e, RecordingError::BadMagic { offset: 0 }) {
        return anyhow::anyhow!(
            "{shown}: {e}\nhint: `rigscope recover {shown} --out FIXED.mcap` rebuilds what it can"
        );
    }
    let convert = format!("`rigscope convert {shown} --rig RIG --out OUT.mcap`");
    match sniff_format(path) {
        Some(format) => anyhow::anyhow!(
            "{shown} is a {} file, not an MCAP recording (bad magic at byte offset 0): \
             `info` reads recordings only.\n\
             hint: {convert} reads it into one (RIG: a rig file that maps its columns or \
             signals to channels)",
            format.name()
        ),
        None => anyhow::anyhow!(
            "{shown} is not an MCAP recording ({e}), and not a CSV, WAV or CAN log rigscope \
             recognises\nhint: {convert} reads CSV, WAV and CAN logs"
        ),
    }
}

/// The format of a file from its first bytes, if rigscope reads it.
fn sniff_format(path: &Path) -> Option<rigscope::rig::FileFormat> {
    use std::io::Read as _;
    let mut head = Vec::new();
    std::fs::File::open(path)
        .ok()?
        .take(rigscope::acquire::detect::HEAD_BYTES as u64)
        .read_to_end(&mut head)
        .ok()?;
    rigscope::acquire::detect::detect(&head)
        .ok()
        .map(|d| d.format)
        .filter(|&f| f != rigscope::rig::FileFormat::Mcap)
}

#[derive(Args, Debug)]
#[command(after_help = "\
Examples:
  rigscope recover recordings/truncated.mcap --out fixed.mcap")]
pub struct RecoverArgs {
    /// The truncated or damaged recording (also its `.NAME.partial` file).
    pub file: PathBuf,
    #[arg(long, value_name = "FIXED")]
    pub out: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

pub fn recover(args: &RecoverArgs) -> Result<()> {
    let file = std::fs::File::open(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let mut out = super::output::OutputFile::create(&args.out, args.force)?;
    // Read a chunk at a time and written straight to the file.
    let report = recording::recover_from(file, out.seekable())
        .with_context(|| format!("recovering {}", args.file.display()))?;
    out.finish()?;
    println!(
        "recovered {}: {} chunks, {} messages, {} samples kept; {} bytes dropped after offset {}{}",
        args.out.display(),
        report.chunks_kept,
        report.messages_kept,
        report.samples_kept,
        report.bytes_dropped,
        report.last_good_offset,
        report
            .stop_reason
            .as_deref()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default()
    );
    for lost in &report.lost {
        println!(
            "lost {} (damaged bytes {}..{}: {}); recorded as a gap event",
            lost.times(),
            lost.from_offset,
            lost.to_offset
                .map_or("the end".to_string(), |o| o.to_string()),
            lost.reason
        );
    }
    if report.channels_rebuilt {
        println!(
            "the channel list (metadata rigscope.channels) was damaged or lost: rebuilt \
             from the channel records"
        );
    }
    if let Some(t) = report.last_time_ns {
        println!("last sample kept at t = {:.3} s", t as f64 / 1e9);
    }
    if report.messages_kept == 0 && !report.input_complete {
        bail!(
            "nothing recovered from {}: no whole message before or after the damage \
             ({} holds the file's header records only)",
            args.file.display(),
            args.out.display()
        );
    }
    Ok(())
}
