//! Building pipeline sources from the rig file's `[source]` tables: this
//! is where paths are opened, ports and sockets named, and the rig's
//! channels handed to the decoder of each source.

use super::simulate::{plan, sim_source};
use anyhow::{Context, Result, bail};
use rigscope::acquire::Overflow;
use rigscope::acquire::can::dbc::Dbc;
use rigscope::acquire::can::{CanDecoder, CanLogFile, CanLogFormat};
use rigscope::acquire::serial::{DecoderConfig, LineDecoder};
use rigscope::acquire::wav::WavDecoder;
use rigscope::excitation::ExcitationSpec;
use rigscope::model::{Hold, Model};
use rigscope::pipeline::Source;
use rigscope::pipeline::can::CanSource;
use rigscope::pipeline::files::{CsvSource, SerialSource, WavSource};
use rigscope::pipeline::replay::{ReplayOptions, ReplaySource};
use rigscope::rig::{
    Channel, DbcSelect, Delimiter, FieldRef, FileFormat, Origin, Pacing, Rig, SourceKind,
    SourceSpec, TimeUnit,
};
use std::path::{Path, PathBuf};

/// Options of the simulated source given on the command line.
#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    pub excitation: Option<String>,
    pub rate_hz: Option<f64>,
    /// Length of the excitation (a chirp's sweep, a random signal's period).
    pub length_s: Option<f64>,
}

/// The channels a source reads: those naming it, and those naming no
/// source that have a mapping for its kind.
pub fn channels_for(
    rig: &Rig,
    spec: &SourceSpec,
    has_mapping: impl Fn(&Channel) -> bool,
) -> Vec<Channel> {
    rig.channels
        .iter()
        .filter(|c| match &c.source {
            Some(name) => *name == spec.name,
            None => has_mapping(c),
        })
        .cloned()
        .collect()
}

fn can_mapped(c: &Channel) -> bool {
    c.mapping.can.is_some() || c.mapping.dbc_signal.is_some()
}

/// Reads and parses a DBC file (errors name it and the line).
fn read_dbc(path: Option<&Path>) -> Result<Option<Dbc>> {
    let Some(p) = path else {
        return Ok(None);
    };
    let bytes =
        std::fs::read(p).with_context(|| format!("cannot read DBC file {}", p.display()))?;
    Ok(Some(Dbc::parse(&bytes, &p.display().to_string())?))
}

/// The decoder of a CAN source (a live bus or a CAN log): the rig's
/// channels for it, plus the DBC signals its `signals`/`messages` select.
pub fn can_decoder(
    rig: &Rig,
    spec: &SourceSpec,
    dbc: Option<&Path>,
    select: &DbcSelect,
) -> Result<CanDecoder> {
    let channels = channels_for(rig, spec, can_mapped);
    let dbc = read_dbc(dbc)?;
    Ok(CanDecoder::with_dbc(
        &spec.name,
        &channels,
        dbc.as_ref(),
        select,
    )?)
}

/// A source for one `[source]` table.
pub fn build(rig: &Rig, spec: &SourceSpec, sim: &SimOptions) -> Result<Box<dyn Source>> {
    match &spec.kind {
        SourceKind::Sim {
            excitation,
            rate_hz,
            ..
        } => {
            rig.model_for(&format!("the simulated source `{}`", spec.name))?;
            let model = Model::from_rig(rig)?;
            let text = sim.excitation.clone().unwrap_or_else(|| excitation.clone());
            let exc: ExcitationSpec = text
                .parse()
                .with_context(|| format!("{}: excitation", spec.origin))?;
            let rate = sim.rate_hz.unwrap_or(*rate_hz);
            let run = plan(
                &model.ss,
                exc,
                sim.length_s.unwrap_or(3600.0),
                rate,
                Hold::First,
                None,
                20.0,
            )?;
            let start_ns = if spec.pacing == Pacing::Realtime {
                rigscope::pipeline::sim::now_ns()
            } else {
                0
            };
            let mut source = sim_source(rig, model.ss, run, spec.pacing, start_ns);
            source.name = spec.name.clone();
            if spec.pacing == Pacing::Realtime {
                // 10 ms blocks: what is in flight at a crash stays small.
                source.block_rows = ((rate / 100.0).round() as usize).max(1);
            }
            Ok(Box::new(source))
        }
        SourceKind::Can {
            interface,
            dbc,
            fd,
            dbc_select,
        } => live_can(rig, spec, interface, dbc.as_deref(), *fd, dbc_select),
        SourceKind::File {
            path,
            format,
            dbc,
            dbc_select,
            ..
        } => {
            let choice = format_choice(spec, path, *format);
            file_source(rig, spec, path, *format, dbc.as_deref(), dbc_select, choice)
        }
        SourceKind::Serial { port, .. } => {
            // Fail before recording starts, not after: a board that is not
            // plugged in is the commonest bench mistake.
            if port.starts_with("/dev/") && !Path::new(port).exists() {
                bail!(
                    "{}: serial port {port} does not exist (is the board plugged in? `--source sim` records the simulated rig)",
                    spec.origin
                );
            }
            let channels = rigscope::acquire::serial::serial_channels(rig, spec);
            if channels.is_empty() {
                bail!(
                    "{}: source `{}` has no channels: give [[channel]] tables a `field`",
                    spec.origin,
                    spec.name
                );
            }
            Ok(Box::new(SerialSource {
                spec: spec.clone(),
                channels,
            }))
        }
    }
}

#[cfg(feature = "socketcan")]
fn live_can(
    rig: &Rig,
    spec: &SourceSpec,
    interface: &str,
    dbc: Option<&Path>,
    fd: bool,
    select: &DbcSelect,
) -> Result<Box<dyn Source>> {
    let decoder = can_decoder(rig, spec, dbc, select)?;
    let frames = rigscope::acquire::can::SocketCanSource::open(interface, fd)
        .with_context(|| format!("{}: CAN interface {interface}", spec.origin))?;
    Ok(Box::new(CanSource {
        name: spec.name.clone(),
        frames,
        decoder,
        overflow: Overflow::DropAndCount,
        realtime: false,
    }))
}

#[cfg(not(feature = "socketcan"))]
fn live_can(
    _rig: &Rig,
    spec: &SourceSpec,
    interface: &str,
    _dbc: Option<&Path>,
    _fd: bool,
    _select: &DbcSelect,
) -> Result<Box<dyn Source>> {
    bail!(
        "{}: CAN interface {interface}: this build has no SocketCAN support (feature `socketcan`)",
        spec.origin
    )
}

/// How a file source's format was chosen: (InputReport.format_from,
/// formats tried first).
type Choice = (String, Vec<String>);

fn format_choice(spec: &SourceSpec, path: &Path, format: FileFormat) -> Choice {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let by_ext = FileFormat::from_extension(ext) == Some(format);
    let from = match (&spec.origin, by_ext) {
        (Origin::Override { .. } | Origin::Argument { .. }, true) => {
            format!("from the extension .{ext}")
        }
        (_, true) => format!("from the rig's `format` or the extension .{ext}"),
        _ => "from the rig's `format`".to_string(),
    };
    (from, Vec::new())
}

fn can_log_format(format: FileFormat) -> Option<CanLogFormat> {
    Some(match format {
        FileFormat::Candump => CanLogFormat::Candump,
        FileFormat::Asc => CanLogFormat::Asc,
        FileFormat::Blf => CanLogFormat::Blf,
        FileFormat::Trc => CanLogFormat::Trc,
        FileFormat::PythonCanCsv => CanLogFormat::PythonCanCsv,
        _ => return None,
    })
}

/// The format of a file whose rig names none, from its first bytes.
fn detect_file(spec: &SourceSpec, path: &Path) -> Result<(FileFormat, Choice)> {
    use std::io::Read as _;
    let file = std::fs::File::open(path)
        .with_context(|| format!("{}: cannot open {}", spec.origin, path.display()))?;
    let mut head = Vec::with_capacity(rigscope::acquire::detect::HEAD_BYTES);
    file.take(rigscope::acquire::detect::HEAD_BYTES as u64)
        .read_to_end(&mut head)
        .with_context(|| format!("reading {}", path.display()))?;
    let d = rigscope::acquire::detect::detect(&head).with_context(|| {
        format!(
            "{}: cannot recognise the format of {} (give the source a `format`)",
            spec.origin,
            path.display()
        )
    })?;
    Ok((d.format, ("from the content".to_string(), d.tried)))
}

fn file_source(
    rig: &Rig,
    spec: &SourceSpec,
    path: &Path,
    format: FileFormat,
    dbc: Option<&Path>,
    select: &DbcSelect,
    choice: Choice,
) -> Result<Box<dyn Source>> {
    let open = || {
        std::fs::File::open(path).with_context(|| match &spec.origin {
            // `convert daq.csv`: the file is the argument; say it once.
            Origin::Argument { .. } => format!("cannot open {}", path.display()),
            origin => format!(
                "{origin}: source `{}`: cannot open {}",
                spec.name,
                path.display()
            ),
        })
    };
    if let Some(log_format) = can_log_format(format) {
        let decoder = can_decoder(rig, spec, dbc, select)?;
        let frames = CanLogFile::new(
            log_format,
            std::io::BufReader::with_capacity(1 << 16, open()?),
            &path.display().to_string(),
        )
        .chosen(&choice.0, choice.1);
        let realtime = spec.pacing == Pacing::Realtime;
        return Ok(Box::new(CanSource {
            name: spec.name.clone(),
            frames,
            decoder,
            overflow: Overflow::Wait,
            realtime,
        }));
    }
    match format {
        FileFormat::Auto => {
            let (detected, choice) = detect_file(spec, path)?;
            file_source(rig, spec, path, detected, dbc, select, choice)
        }
        FileFormat::Wav => {
            let channels = channels_for(rig, spec, |c| c.mapping.wav_channel.is_some());
            let stream = path.display().to_string();
            // The decoder's errors name the file; the rig's mapping errors
            // get it from the context.
            let decoder = WavDecoder::open(
                std::io::BufReader::new(open()?),
                &stream,
                &channels,
                &spec.name,
            )
            .with_context(|| format!("reading {}", path.display()))?;
            Ok(Box::new(WavSource {
                name: spec.name.clone(),
                decoder,
                pacing: spec.pacing,
                t0_ns: 0,
            }))
        }
        FileFormat::Mcap => {
            let file = std::fs::File::open(path).with_context(|| match &spec.origin {
                Origin::Argument { .. } => format!("cannot read {}", path.display()),
                origin => format!(
                    "{origin}: source `{}`: cannot read {}",
                    spec.name,
                    path.display()
                ),
            })?;
            let reader = rigscope::recording::RecordingReader::open(file)
                .with_context(|| format!("reading {}", path.display()))?;
            let speed = (spec.pacing == Pacing::Realtime).then_some(1.0);
            Ok(Box::new(ReplaySource {
                name: spec.name.clone(),
                reader,
                options: ReplayOptions {
                    speed,
                    from_s: None,
                    to_s: None,
                },
            }))
        }
        FileFormat::Csv => {
            let SourceKind::File {
                delimiter,
                time_field,
                time_unit,
                all_fields,
                ..
            } = &spec.kind
            else {
                unreachable!("a file source")
            };
            let mut channels = channels_for(rig, spec, |c| c.mapping.field.is_some());
            if *all_fields {
                let more = header_channels(rig, spec, path, &channels)?;
                channels.extend(more);
            }
            let config = DecoderConfig::csv_file(
                &path.display().to_string(),
                spec.origin.clone(),
                *delimiter,
                time_field.clone(),
                *time_unit,
            );
            let decoder = LineDecoder::new(config, &channels)
                .with_context(|| format!("reading {}", path.display()))?;
            let group = rigscope::acquire::serial::channel_group(spec, &channels);
            let reader = std::io::BufReader::new(open()?);
            Ok(Box::new(CsvSource {
                name: spec.name.clone(),
                reader,
                decoder,
                group,
                pacing: spec.pacing,
            }))
        }
        other => bail!("{}: no reader for format {}", spec.origin, other.name()),
    }
}

/// `fields = "all"`: the channels the CSV header of `path` adds to the
/// source's explicit `channels`.
fn header_channels(
    rig: &Rig,
    spec: &SourceSpec,
    path: &Path,
    channels: &[Channel],
) -> Result<Vec<Channel>> {
    use rigscope::acquire::serial::fields::{HEAD_BYTES, header_channels};
    use std::io::Read;
    let SourceKind::File {
        delimiter,
        time_field,
        ..
    } = &spec.kind
    else {
        unreachable!("a file source")
    };
    let mut head = Vec::with_capacity(HEAD_BYTES);
    std::fs::File::open(path)
        .and_then(|f| f.take(HEAD_BYTES as u64).read_to_end(&mut head))
        .with_context(|| format!("{}: cannot read {}", spec.origin, path.display()))?;
    let taken: Vec<String> = rig.channels.iter().map(|c| c.name.clone()).collect();
    header_channels(
        &head,
        head.len() == HEAD_BYTES,
        &path.display().to_string(),
        *delimiter,
        time_field,
        channels,
        &taken,
        &spec.name,
        &spec.origin,
    )
    .with_context(|| format!("{}: `fields = \"all\"`", spec.origin))
}

/// A file source for `path` decoded as the rig's file source of that format
/// would be (its name, delimiter, time column and unit, DBC), else with the
/// defaults (first column in seconds); a candump log takes `dbc`, else the
/// source's, else any `dbc` the rig names.
pub fn file_spec(rig: &Rig, path: &Path, format: FileFormat, dbc: Option<PathBuf>) -> SourceSpec {
    let template = rig.sources.iter().find_map(|s| match &s.kind {
        SourceKind::File {
            format: f,
            delimiter,
            time_field,
            time_unit,
            dbc,
            dbc_select,
            ..
        } if *f == format => Some((
            s.name.clone(),
            *delimiter,
            time_field.clone(),
            *time_unit,
            (dbc.clone(), dbc_select.clone()),
        )),
        _ => None,
    });
    let default_name = match format {
        FileFormat::Csv => "csv",
        FileFormat::Wav => "wav",
        FileFormat::Mcap => "replay",
        f if f.is_can_log() => "can",
        _ => "file",
    };
    let (name, delimiter, time_field, time_unit, (own_dbc, own_select)) =
        template.unwrap_or_else(|| {
            (
                default_name.to_string(),
                Delimiter::Auto,
                FieldRef::Index(0),
                TimeUnit::S,
                (None, DbcSelect::None),
            )
        });
    // A CAN log converted with a rig whose CAN source selects DBC signals
    // takes the same selection.
    let any_select = || {
        rig.sources.iter().find_map(|s| match &s.kind {
            SourceKind::Can { dbc_select, .. } | SourceKind::File { dbc_select, .. }
                if *dbc_select != DbcSelect::None =>
            {
                Some(dbc_select.clone())
            }
            _ => None,
        })
    };
    let dbc_select = match own_select {
        DbcSelect::None if format.is_can_log() || format == FileFormat::Auto => {
            any_select().unwrap_or(DbcSelect::None)
        }
        other => other,
    };
    let any_dbc = || {
        rig.sources.iter().find_map(|s| match &s.kind {
            SourceKind::Can { dbc, .. } | SourceKind::File { dbc, .. } => dbc.clone(),
            _ => None,
        })
    };
    SourceSpec {
        name,
        kind: SourceKind::File {
            path: path.to_path_buf(),
            format,
            delimiter,
            time_field,
            time_unit,
            dbc: dbc.or(own_dbc).or_else(any_dbc),
            all_fields: rig.sources.iter().find_map(|s| match &s.kind {
                SourceKind::File {
                    format: f,
                    all_fields,
                    ..
                } if *f == format => Some(*all_fields),
                _ => None,
            }) == Some(true),
            dbc_select,
        },
        pacing: Pacing::Max,
        // Not a `--set`: the file named on the command line.
        origin: Origin::Argument {
            argument: format!("convert {}", path.display()),
        },
    }
}
