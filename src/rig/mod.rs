//! Rig descriptions: the typed, checked contents of a `rigs/*.toml` file.
//!
//! This module owns the rig file format: the raw TOML document with the
//! origin (file, line, column, or a `--set` argument) of every value, the
//! one step that turns it into the typed [`Rig`], and the errors that name
//! where a bad value came from. It must not build matrices or simulate:
//! that is `model`'s job.

mod doc;
mod effective;
mod parse;

pub use doc::{Origin, Override};
pub use parse::RigError;

use std::path::PathBuf;

/// A checked rig description. Every quantity in SI units; names as in the
/// rig file.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    pub name: String,
    pub description: String,
    /// `[model]`, `[drive]` and `[harvester]`: the mechanics and the
    /// generator. `None` for a rig that only logs (no `[model]` and no
    /// `[harvester]`): it records, replays and converts, but cannot be
    /// simulated or identified ([`Rig::model_for`] says so).
    pub model: Option<RigModel>,
    /// The TOML text exactly as read (recorded into recordings later).
    pub text: String,
    /// Where the text came from (a path, or e.g. "<builtin>").
    pub origin: String,
    /// The `--set` overrides applied on top of `text`, in order.
    pub overrides: Vec<Override>,
    /// `[[channel]]` tables, in file order.
    pub channels: Vec<Channel>,
    /// `[source]` or `[[source]]` tables, in file order (empty: none given).
    pub sources: Vec<SourceSpec>,
}

/// One measured (or simulated) channel, `[[channel]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// `name` (required, unique): `signals/<name>` in the viewer.
    pub name: String,
    /// `quantity` (required): one the model knows (`base_displacement`,
    /// `base_acceleration`, `top_displacement`, `top_acceleration`,
    /// `bottom_displacement`, `bottom_acceleration`,
    /// `relative_displacement`, `relative_velocity`, `voltage`, `current`,
    /// `force`), `impact_force` (an impact hammer's force transducer, N:
    /// the input of `rigscope identify --modal`; not modelled), or any
    /// other word (e.g. `temperature`), which is recorded but not modelled;
    /// `vehicle_speed` (unit `m/s`, `km/h`, `kph` or `mph`) is a road
    /// test's speed, which `identify` turns the wheel's motion into a road
    /// with and `simulate` fills with a road excitation's speed.
    pub quantity: String,
    /// `unit` (required, except with a `dbc_signal`: then empty here and
    /// the DBC's unit where the decoder is built), e.g. `V`, `m/s^2`.
    pub unit: String,
    /// `scale` (default 1): engineering value = raw * scale + offset.
    pub scale: f64,
    /// `offset` (default 0).
    pub offset: f64,
    /// `harvester` (0-based, default 0): which harvester/corner a
    /// per-harvester quantity belongs to where a rig has several.
    pub harvester: usize,
    /// `description` (default "").
    pub description: String,
    /// `source` (default: every source that has a mapping for it): the
    /// `name` of the `[[source]]` this channel is read from; checked
    /// against the rig's sources when it declares any.
    pub source: Option<String>,
    /// `noise_rms` (default 0, in the channel's unit): sensor noise the
    /// simulated source adds.
    pub noise_rms: f64,
    /// `resolution` (default 0 = none, in the channel's unit): the
    /// simulated source quantises to this step.
    pub resolution: f64,
    /// How each source kind finds this channel.
    pub mapping: ChannelMapping,
    /// Where the `[[channel]]` table starts, for start-up errors.
    pub origin: Origin,
}

/// The per-source-kind mapping keys of a channel; any number may be given.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ChannelMapping {
    /// `field` for serial lines and CSV files: a 0-based index or a header
    /// name (`field = 3`, `field = "accel_z"`).
    pub field: Option<FieldRef>,
    /// `wav_channel` (0-based) for WAV files.
    pub wav_channel: Option<usize>,
    /// `full_scale`: the engineering value at digital full scale (WAV).
    pub full_scale: Option<f64>,
    /// `dbc_signal = "Message.Signal"` for CAN with a DBC file.
    pub dbc_signal: Option<String>,
    /// `can = { id = 0x101, start_bit = 0, length = 16, byte_order =
    /// "little_endian", signed = true }` for CAN without a DBC.
    pub can: Option<CanSignal>,
}

/// A field of a delimited line: by position or by header name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FieldRef {
    Index(usize),
    Name(String),
}

/// A CAN signal declared inline in the rig file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CanSignal {
    /// `id`: 11-bit standard, or 29-bit extended when `extended = true` or
    /// the id exceeds 0x7FF.
    pub id: u32,
    /// `extended` (default: id > 0x7FF).
    pub extended: bool,
    /// `start_bit` (DBC convention: for big-endian the MSB's bit number).
    pub start_bit: u16,
    /// `length` in bits, 1..=64.
    pub length: u16,
    /// `byte_order`: `little_endian` (Intel) or `big_endian` (Motorola).
    pub byte_order: ByteOrder,
    /// `signed` (default false): two's complement.
    pub signed: bool,
    /// `mux_start_bit`, `mux_length`, `mux_value` (all three or none):
    /// decode only when the frame's multiplexor signal (same byte order)
    /// equals `mux_value`.
    pub mux: Option<Multiplex>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Multiplex {
    pub start_bit: u16,
    pub length: u16,
    pub value: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    LittleEndian,
    BigEndian,
}

/// One `[source]` / `[[source]]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceSpec {
    /// `name` (default: the kind, then `kind2`, `kind3` for repeats);
    /// channel group name in recordings.
    pub name: String,
    pub kind: SourceKind,
    /// `pacing`: `realtime` or `max` (default: realtime for sim, max for
    /// file; live sources are always real time and do not take the key).
    pub pacing: Pacing,
    pub origin: Origin,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    Realtime,
    Max,
}

/// Time unit of a timestamp field: `time_unit = "s" | "ms" | "us" | "ns"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeUnit {
    S,
    Ms,
    Us,
    Ns,
}

/// Field separator of delimited lines: `delimiter = "comma" | "tab" |
/// "whitespace" | "auto"` (default auto: the first of comma, tab,
/// whitespace the header or first line contains).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delimiter {
    Comma,
    Tab,
    Whitespace,
    Auto,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SourceKind {
    /// `kind = "serial"`: `port` (required), `baud` (default 115200),
    /// `delimiter`, `header` (default false: whether the first line names
    /// the fields), `time_field` (optional device timestamp field),
    /// `time_unit` (default "s").
    Serial {
        port: String,
        baud: u32,
        delimiter: Delimiter,
        header: bool,
        time_field: Option<FieldRef>,
        time_unit: TimeUnit,
    },
    /// `kind = "can"`: `interface` (required, e.g. "can0"), `dbc` (optional
    /// path, relative to the rig file, resolved here), `fd` (default false).
    Can {
        interface: String,
        dbc: Option<std::path::PathBuf>,
        fd: bool,
        /// `signals = "all"` / `messages = [...]`: channels from the DBC.
        dbc_select: DbcSelect,
    },
    /// `kind = "file"`: `path` (required, relative to the rig file,
    /// resolved here); `format = "csv" | "wav" | "candump" | "mcap" |
    /// "asc" | "blf" | "trc" | "python-can-csv"`, else from the extension
    /// (.csv, .wav, .log for candump, .mcap, .asc, .blf, .trc), else
    /// recognised from the content when opened ([`FileFormat::Auto`]);
    /// CSV: `delimiter`, `time_field` (default the first column),
    /// `time_unit` (default "s"), `fields = "all"` (every numeric column
    /// of the header becomes a channel, next to the `[[channel]]` tables);
    /// candump: `dbc`.
    File {
        path: std::path::PathBuf,
        format: FileFormat,
        delimiter: Delimiter,
        time_field: FieldRef,
        time_unit: TimeUnit,
        dbc: Option<std::path::PathBuf>,
        /// CSV `fields = "all"`.
        all_fields: bool,
        /// candump: `signals = "all"` / `messages = [...]`.
        dbc_select: DbcSelect,
    },
    /// `kind = "sim"`: `excitation` (a SPEC, required), `rate_hz` (default
    /// 1000), `seed` (default 0, for the sensor noise).
    Sim {
        excitation: String,
        rate_hz: f64,
        seed: u64,
    },
}

/// Which DBC signals a CAN source records besides its `[[channel]]` tables:
/// `signals = "all"` (every signal of every message) or `messages =
/// ["ABS_1", "0x1A0"]` (every signal of those messages, by name or id).
/// Each becomes a channel `Message.Signal`, unit from the DBC, quantity
/// `signal`; a `[[channel]]` with that `dbc_signal` wins.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum DbcSelect {
    #[default]
    None,
    All {
        origin: Origin,
    },
    Messages {
        names: Vec<String>,
        origin: Origin,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileFormat {
    Csv,
    Wav,
    Candump,
    Mcap,
    /// Vector ASC (`format = "asc"`, `.asc`).
    Asc,
    /// Vector BLF (`format = "blf"`, `.blf`).
    Blf,
    /// PEAK PCAN-View TRC (`format = "trc"`, `.trc`).
    Trc,
    /// python-can's CSV log (`format = "python-can-csv"`).
    PythonCanCsv,
    /// No `format` and an extension that names none: recognised from the
    /// content when the file is opened ([`crate::acquire::detect`]).
    Auto,
}

impl FileFormat {
    /// Every format a rig may name, with its `format` value.
    pub const NAMED: [(FileFormat, &'static str); 8] = [
        (FileFormat::Csv, "csv"),
        (FileFormat::Wav, "wav"),
        (FileFormat::Candump, "candump"),
        (FileFormat::Mcap, "mcap"),
        (FileFormat::Asc, "asc"),
        (FileFormat::Blf, "blf"),
        (FileFormat::Trc, "trc"),
        (FileFormat::PythonCanCsv, "python-can-csv"),
    ];

    /// The rig file's `format` value ("auto" for [`FileFormat::Auto`]).
    pub fn name(self) -> &'static str {
        Self::NAMED
            .iter()
            .find(|(f, _)| *f == self)
            .map_or("auto", |(_, n)| n)
    }

    /// The format an extension names (case-insensitive), if any.
    pub fn from_extension(ext: &str) -> Option<FileFormat> {
        match ext.to_ascii_lowercase().as_str() {
            "csv" => Some(FileFormat::Csv),
            "wav" => Some(FileFormat::Wav),
            "log" => Some(FileFormat::Candump),
            "mcap" => Some(FileFormat::Mcap),
            "asc" => Some(FileFormat::Asc),
            "blf" => Some(FileFormat::Blf),
            "trc" => Some(FileFormat::Trc),
            _ => None,
        }
    }

    /// A CAN log read into frames and decoded with a DBC.
    pub fn is_can_log(self) -> bool {
        matches!(
            self,
            FileFormat::Candump
                | FileFormat::Asc
                | FileFormat::Blf
                | FileFormat::Trc
                | FileFormat::PythonCanCsv
        )
    }
}

/// What a rig with a model has: `[model]` (layout and drive kind),
/// `[drive]` and `[harvester]`.
#[derive(Clone, Debug, PartialEq)]
pub struct RigModel {
    pub layout: Layout,
    pub drive: Drive,
    pub harvester: Harvester,
}

/// A rig without `[model]` was asked for its model.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "rig {rig} has no [model] table: {purpose} needs the mechanics ([model] with layout, drive, \
     m1_kg, m2_kg, k1_n_per_m, k2_n_per_m, c1_ns_per_m, c2_ns_per_m) and a [harvester] (bl_tm, \
     coil_resistance_ohm, coil_inductance_h, load_resistance_ohm); see rigs/thesis-2dof-halbach.toml"
)]
pub struct NoModel {
    /// The rig's origin (its path, or e.g. `<built-in ...>`).
    pub rig: String,
    /// What needed it, e.g. "frf", "identify", "the simulated source".
    pub purpose: String,
}

/// The mechanical layout. The wheel (bottom) side of every corner is a mass
/// on a tyre spring and damper to the road; the strut (spring, damper and
/// harvester) joins it to the body (top) mass.
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// 2-DOF: `[model] m1_kg, m2_kg, k1_n_per_m, k2_n_per_m, c1_ns_per_m, c2_ns_per_m`.
    QuarterCar { corner: Corner, m2_kg: f64 },
    /// 4-DOF: body heave and pitch, front and rear wheel.
    HalfCar {
        body: Body,
        front: Corner,
        rear: Corner,
    },
    /// 7-DOF: body heave, pitch and roll, four wheels.
    FullCar {
        body: Body,
        front: Corner,
        rear: Corner,
    },
}

/// One corner: the wheel (bottom) mass with its tyre, and the strut spring
/// and damper to the body. Keys as in the quarter car: `m1_kg`,
/// `k1_n_per_m`, `c1_ns_per_m` (wheel and tyre), `k2_n_per_m`,
/// `c2_ns_per_m` (suspension).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    pub m1_kg: f64,
    pub k1_n_per_m: f64,
    pub c1_ns_per_m: f64,
    pub k2_n_per_m: f64,
    pub c2_ns_per_m: f64,
}

/// The rigid body of a half or full car.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// `body_mass_kg`
    pub mass_kg: f64,
    /// `pitch_inertia_kg_m2`
    pub pitch_inertia_kg_m2: f64,
    /// `roll_inertia_kg_m2` (full car only; 0 for a half car)
    pub roll_inertia_kg_m2: f64,
    /// `front_axle_m`: centre of gravity to the front axle.
    pub front_axle_m: f64,
    /// `rear_axle_m`: centre of gravity to the rear axle.
    pub rear_axle_m: f64,
    /// `left_track_m`: centre of gravity to the left wheels (full car only).
    pub left_track_m: f64,
    /// `right_track_m`: centre of gravity to the right wheels (full car only).
    pub right_track_m: f64,
}

/// How the strut's relative motion drives the generator (`[model] drive`
/// selects the variant; its keys live in the `[drive]` table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Magnets on the wheel side, coil on the body side (thesis eq 4.10).
    Direct {
        /// `magnet_mass_kg`, added to the wheel mass (default 0).
        magnet_mass_kg: f64,
        /// `coil_mass_kg`, added to the body side (default 0).
        coil_mass_kg: f64,
        /// `mechanical_damping_ns_per_m`, extra strut damping (default 0).
        mechanical_damping_ns_per_m: f64,
    },
    /// Rack and pinion: coil and magnets move in opposite directions
    /// (thesis section 4.2, Table 4.2). The coil-to-magnet speed is
    /// `(1 + amplification)` times the strut speed.
    DoubleSpeed {
        magnet_mass_kg: f64,
        coil_mass_kg: f64,
        pinion_mass_kg: f64,
        pinion_inertia_kg_m2: f64,
        pinion_radius_m: f64,
        /// `amplification`, n of eq 4.13 (default 1).
        amplification: f64,
        /// `mechanical_damping_ns_per_m`, c_s (thesis: 32 Ns/m).
        mechanical_damping_ns_per_m: f64,
    },
    /// Arm-teeth flywheel and gearbox to a rotary generator (thesis section
    /// 4.3, Table 4.3). The EMF is `k_e * j / r_e * v_rel` with
    /// `k_e = bl_tm * rotor_radius_m`.
    Indirect {
        /// `gear_ratio`, j.
        gear_ratio: f64,
        /// `rotor_radius_m`, r_g.
        rotor_radius_m: f64,
        /// `equivalent_radius_m`, r_e.
        equivalent_radius_m: f64,
        /// `equivalent_mass_kg`, m_s (eq 4.18): given, or computed from the
        /// component inertias in the rig file.
        equivalent_mass_kg: f64,
        /// `loss_damping_ns_per_m`, c_L: given, or computed from the
        /// efficiencies in the rig file.
        loss_damping_ns_per_m: f64,
    },
}

/// The generator's electrical side, `[harvester]`. One identical harvester
/// sits in every strut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Harvester {
    pub bl_tm: f64,
    pub coil_resistance_ohm: f64,
    pub coil_inductance_h: f64,
    pub load_resistance_ohm: f64,
}

impl Rig {
    /// The model, or why there is none (a logging-only rig).
    pub fn model(&self) -> Result<&RigModel, NoModel> {
        self.model_for("a model of the rig")
    }

    /// As [`Rig::model`], with `purpose` (e.g. "frf") named in the error.
    pub fn model_for(&self, purpose: &str) -> Result<&RigModel, NoModel> {
        self.model.as_ref().ok_or_else(|| NoModel {
            rig: self.origin.clone(),
            purpose: purpose.to_string(),
        })
    }

    /// The load resistance of the harvester, when the rig has a model
    /// (for the power derived from voltage channels).
    pub fn load_resistance_ohm(&self) -> Option<f64> {
        self.model.as_ref().map(|m| m.harvester.load_resistance_ohm)
    }

    /// The harvester (corner) of the `[[channel]]` named `name`; 0 for a
    /// channel the rig file does not declare.
    pub fn harvester_of(&self, name: &str) -> usize {
        self.channels
            .iter()
            .find(|c| c.name == name)
            .map_or(0, |c| c.harvester)
    }

    /// Parse and check a rig file's text; `origin` names it in errors
    /// (usually its path; relative `path` and `dbc` keys of sources are
    /// resolved against its directory, or the current directory for an
    /// origin such as `<built-in ...>`). `overrides` are `--set key=value`
    /// arguments, applied on top of the text and checked the same way;
    /// they reach keys of plain tables (`source.port` of a lone
    /// `[source]`), not of arrays of tables (`[[channel]]`, `[[source]]`).
    pub fn parse(text: &str, origin: &str, overrides: &[Override]) -> Result<Rig, RigError> {
        parse::parse_rig(text, origin, overrides)
    }

    /// Read a rig file from disk.
    pub fn load(path: &std::path::Path, overrides: &[Override]) -> Result<Rig, RigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: PathBuf::from(path),
            source,
        })?;
        Self::parse(&text, &path.display().to_string(), overrides)
    }

    /// The same rig with one more override (e.g. `harvester.bl_tm`), checked
    /// as `--set` is. Used by identification to move parameters.
    pub fn with_value(&self, key: &str, value: f64) -> Result<Rig, RigError> {
        let mut overrides = self.overrides.clone();
        overrides.push(Override::number(key, value));
        Self::parse(&self.text, &self.origin, &overrides)
    }

    /// The value of a numeric key as the rig file spells it (e.g.
    /// `model.m1_kg`, `harvester.bl_tm`, `model.front.k1_n_per_m`,
    /// `drive.gear_ratio`), after defaults and derivations.
    pub fn value(&self, key: &str) -> Option<f64> {
        parse::numeric_value(self, key)
    }

    /// Every numeric key this rig has, dotted as in `value`.
    pub fn numeric_keys(&self) -> Vec<String> {
        parse::numeric_keys(self)
    }
}
