//! Building pipeline sources from the rig file's `[source]` tables: this
//! is where paths are opened, ports and sockets named, and the rig's
//! channels handed to the decoder of each source (the decoders are
//! `acquire`'s; this only picks and wires them). Errors name the rig's
//! table (its origin), the file, port or interface.

use crate::acquire::Overflow;
use crate::acquire::can::dbc::{Dbc, DbcError};
use crate::acquire::can::{CanDecoder, CanLogFile, CanLogFormat, DecoderError};
use crate::acquire::serial::fields::FieldsError;
use crate::acquire::serial::{DecoderConfig, LineDecoder, LineError};
use crate::acquire::wav::{WavDecoder, WavError};
use crate::excitation::{ExcitationSpec, SpecError};
use crate::model::frf::InputPattern;
use crate::model::{Hold, Model, ModelError};
use crate::pipeline::Source;
use crate::pipeline::can::CanSource;
use crate::pipeline::files::{CsvSource, SerialSource, WavSource};
use crate::pipeline::replay::{ReplayOptions, ReplaySource};
use crate::pipeline::sim::SimSource;
use crate::recording::RecordingError;
use crate::rig::{
    Channel, DbcSelect, Delimiter, FieldRef, FileFormat, NoModel, Origin, Pacing, Rig, SourceKind,
    SourceSpec, TimeUnit,
};
use crate::simulation::{self, Run, RunError};
use std::path::{Path, PathBuf};

/// Why a source could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("cannot read DBC file {}", path.display())]
    DbcRead {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Dbc(#[from] DbcError),
    #[error(transparent)]
    CanDecoder(#[from] DecoderError),
    #[error(transparent)]
    NoModel(#[from] NoModel),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{origin}: excitation")]
    Excitation {
        origin: String,
        #[source]
        source: SpecError,
    },
    #[error("--speed-kmh must be > 0, got {speed_kmh}")]
    Speed { speed_kmh: f64 },
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(
        "{origin}: serial port {port} does not exist (is the board plugged in? `--source sim` records the simulated rig)"
    )]
    NoPort { origin: String, port: String },
    #[error("{origin}: source `{name}` has no channels: give [[channel]] tables a `field`")]
    NoChannels { origin: String, name: String },
    #[cfg(feature = "socketcan")]
    #[error("{origin}: CAN interface {interface}")]
    CanInterface {
        origin: String,
        interface: String,
        #[source]
        source: crate::acquire::can::source::SourceError,
    },
    #[error(
        "{origin}: CAN interface {interface}: this build has no SocketCAN support (feature `socketcan`)"
    )]
    NoSocketCan { origin: String, interface: String },
    /// `what` names the file, and the rig's source when the rig named it.
    #[error("{what}")]
    Open {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("reading {}", path.display())]
    ReadHead {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: cannot recognise the format of {} (give the source a `format`)", path.display())]
    Unrecognised {
        origin: String,
        path: PathBuf,
        #[source]
        source: crate::acquire::detect::Unrecognised,
    },
    #[error("reading {}", path.display())]
    Wav {
        path: PathBuf,
        #[source]
        source: WavError,
    },
    #[error("reading {}", path.display())]
    Recording {
        path: PathBuf,
        #[source]
        source: RecordingError,
    },
    #[error("reading {}", path.display())]
    Csv {
        path: PathBuf,
        #[source]
        source: LineError,
    },
    #[error("{origin}: cannot read {}", path.display())]
    Header {
        origin: String,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: `fields = \"all\"`")]
    AllFields {
        origin: String,
        #[source]
        source: FieldsError,
    },
    #[error("{origin}: no reader for format {format}")]
    NoReader { origin: String, format: String },
}

type Result<T> = std::result::Result<T, SourceError>;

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
    let bytes = std::fs::read(p).map_err(|source| SourceError::DbcRead {
        path: p.to_path_buf(),
        source,
    })?;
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
            let exc: ExcitationSpec = text.parse().map_err(|source| SourceError::Excitation {
                origin: spec.origin.to_string(),
                source,
            })?;
            let rate = sim.rate_hz.unwrap_or(*rate_hz);
            let run = sim_run(exc, sim.length_s.unwrap_or(3600.0), rate)?;
            let start_ns = if spec.pacing == Pacing::Realtime {
                crate::pipeline::sim::now_ns()
            } else {
                0
            };
            let mut source = SimSource::for_rig(rig, model.ss, run, spec.pacing, start_ns);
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
                return Err(SourceError::NoPort {
                    origin: spec.origin.to_string(),
                    port: port.clone(),
                });
            }
            let channels = crate::acquire::serial::serial_channels(rig, spec);
            if channels.is_empty() {
                return Err(SourceError::NoChannels {
                    origin: spec.origin.to_string(),
                    name: spec.name.clone(),
                });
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
    let frames = crate::acquire::can::SocketCanSource::open(interface, fd).map_err(|source| {
        SourceError::CanInterface {
            origin: spec.origin.to_string(),
            interface: interface.to_string(),
            source,
        }
    })?;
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
    Err(SourceError::NoSocketCan {
        origin: spec.origin.to_string(),
        interface: interface.to_string(),
    })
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
    let file = std::fs::File::open(path).map_err(|source| SourceError::Open {
        what: format!("{}: cannot open {}", spec.origin, path.display()),
        source,
    })?;
    let mut head = Vec::with_capacity(crate::acquire::detect::HEAD_BYTES);
    file.take(crate::acquire::detect::HEAD_BYTES as u64)
        .read_to_end(&mut head)
        .map_err(|source| SourceError::ReadHead {
            path: path.to_path_buf(),
            source,
        })?;
    let d = crate::acquire::detect::detect(&head).map_err(|source| SourceError::Unrecognised {
        origin: spec.origin.to_string(),
        path: path.to_path_buf(),
        source,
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
    let open = || open_file(spec, path, "cannot open");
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
            .map_err(|source| SourceError::Wav {
                path: path.to_path_buf(),
                source,
            })?;
            Ok(Box::new(WavSource {
                name: spec.name.clone(),
                decoder,
                pacing: spec.pacing,
                t0_ns: 0,
            }))
        }
        FileFormat::Mcap => {
            let file = open_file(spec, path, "cannot read")?;
            let reader = crate::recording::RecordingReader::open(file).map_err(|source| {
                SourceError::Recording {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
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
            let decoder =
                LineDecoder::new(config, &channels).map_err(|source| SourceError::Csv {
                    path: path.to_path_buf(),
                    source,
                })?;
            let group = crate::acquire::serial::channel_group(spec, &channels);
            let reader = std::io::BufReader::new(open()?);
            Ok(Box::new(CsvSource {
                name: spec.name.clone(),
                reader,
                decoder,
                group,
                pacing: spec.pacing,
            }))
        }
        other => Err(SourceError::NoReader {
            origin: spec.origin.to_string(),
            format: other.name().to_string(),
        }),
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
    use crate::acquire::serial::fields::{HEAD_BYTES, header_channels};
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
        .map_err(|source| SourceError::Header {
            origin: spec.origin.to_string(),
            path: path.to_path_buf(),
            source,
        })?;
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
    .map_err(|source| SourceError::AllFields {
        origin: spec.origin.to_string(),
        source,
    })
}

/// `path` opened for the source `spec`; the error says `what` failed
/// (`cannot open`, `cannot read`) on which file, and for which of the
/// rig's sources when the rig named it.
fn open_file(spec: &SourceSpec, path: &Path, what: &str) -> Result<std::fs::File> {
    std::fs::File::open(path).map_err(|source| SourceError::Open {
        what: match &spec.origin {
            // `convert daq.csv`: the file is the argument; say it once.
            Origin::Argument { .. } => format!("{what} {}", path.display()),
            origin => format!(
                "{origin}: source `{}`: {what} {}",
                spec.name,
                path.display()
            ),
        },
        source,
    })
}

/// The run of a simulated source: `length_s` of `excitation` at `rate_hz`,
/// checked, on a road at the excitation's speed (else 20 km/h).
fn sim_run(excitation: ExcitationSpec, length_s: f64, rate_hz: f64) -> Result<Run> {
    simulation::check_duration_s("--duration-s", length_s)?;
    simulation::check_rate_hz("--rate-hz", rate_hz)?;
    let speed_kmh = excitation.speed_kmh().unwrap_or(20.0);
    if !(speed_kmh > 0.0 && speed_kmh.is_finite()) {
        return Err(SourceError::Speed { speed_kmh });
    }
    Ok(Run {
        excitation,
        duration_s: length_s,
        rate_hz,
        hold: Hold::First,
        pattern: InputPattern::Road {
            speed_m_per_s: speed_kmh / 3.6,
        },
    })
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
