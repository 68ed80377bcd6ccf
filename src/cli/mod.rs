//! The command-line edge: argument structs, rig loading, output files.
//! Everything here may touch files and the terminal; the numbers come from
//! the library.

pub mod bench;
pub mod convert;
pub mod demo;
pub mod dry_run;
pub mod frf;
pub mod identify;
pub mod identify_batch;
mod identify_batch_table;
mod identify_batch_windows;
pub mod identify_corners;
mod identify_drift;
pub mod identify_joint;
mod identify_load;
mod identify_road;
pub mod identify_view;
pub mod identify_windows;
pub mod inspect;
pub mod live;
pub mod modal;
pub mod output;
pub mod ports;
pub mod record;
pub mod recordings;
pub mod report;
mod report_impact;
pub mod simulate;
pub mod sources;
pub mod study;

use anyhow::{Context, Result, bail};
use clap::Args;
use rigscope::rig::{Override, Rig};
use std::path::{Path, PathBuf};

/// The rig files shipped in `rigs/`, built into the binary so that `--rig
/// NAME` works from any directory.
pub const BUILTIN_RIGS: &[(&str, &str)] = &[
    (
        "thesis-2dof-halbach",
        include_str!("../../rigs/thesis-2dof-halbach.toml"),
    ),
    (
        "quarter-car-direct",
        include_str!("../../rigs/quarter-car-direct.toml"),
    ),
    (
        "quarter-car-double-speed",
        include_str!("../../rigs/quarter-car-double-speed.toml"),
    ),
    (
        "quarter-car-indirect",
        include_str!("../../rigs/quarter-car-indirect.toml"),
    ),
    (
        "half-car-indirect",
        include_str!("../../rigs/half-car-indirect.toml"),
    ),
    (
        "full-car-indirect",
        include_str!("../../rigs/full-car-indirect.toml"),
    ),
    (
        "quarter-car-road",
        include_str!("../../rigs/quarter-car-road.toml"),
    ),
    (
        "half-car-road",
        include_str!("../../rigs/half-car-road.toml"),
    ),
    (
        "full-car-four-poster",
        include_str!("../../rigs/full-car-four-poster.toml"),
    ),
    (
        "full-car-road",
        include_str!("../../rigs/full-car-road.toml"),
    ),
    (
        "thesis-2dof-bench",
        include_str!("../../rigs/thesis-2dof-bench.toml"),
    ),
    (
        "thesis-2dof-shaker",
        include_str!("../../rigs/thesis-2dof-shaker.toml"),
    ),
    (
        "thesis-2dof-wav",
        include_str!("../../rigs/thesis-2dof-wav.toml"),
    ),
    // Its file source's path is relative to the rig file: by name only from
    // the checkout's top directory.
    (
        "thesis-2dof-hammer",
        include_str!("../../rigs/thesis-2dof-hammer.toml"),
    ),
    // No model: logs a CAN bus (its paths are relative to the rig file, so
    // by name only from the checkout's top directory).
    ("can-logger", include_str!("../../rigs/can-logger.toml")),
];

/// `--rig` and `--set`, shared by every command that takes a rig.
#[derive(Args, Debug, Clone)]
pub struct RigArgs {
    /// Rig description file (TOML), or the name of a built-in rig
    /// (thesis-2dof-halbach, quarter-car-direct, quarter-car-double-speed,
    /// quarter-car-indirect, half-car-indirect, full-car-indirect,
    /// quarter-car-road, half-car-road, full-car-road, full-car-four-poster,
    /// thesis-2dof-bench,
    /// thesis-2dof-shaker, thesis-2dof-wav, thesis-2dof-hammer, can-logger).
    #[arg(long, value_name = "FILE")]
    pub rig: PathBuf,
    /// Override one rig key, e.g. `--set harvester.bl_tm=86.8`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl RigArgs {
    pub fn load(&self) -> Result<Rig> {
        load_rig(&self.rig, &self.set)
    }
}

/// Load a rig file, or a built-in rig by name when no such file exists.
pub fn load_rig(path: &Path, set: &[String]) -> Result<Rig> {
    let overrides = parse_overrides(set)?;
    if path.exists() {
        return Rig::load(path, &overrides).map_err(anyhow::Error::new);
    }
    let name = path.to_string_lossy();
    let name = name.trim_end_matches(".toml").trim_start_matches("rigs/");
    match BUILTIN_RIGS.iter().find(|(n, _)| *n == name) {
        Some((n, text)) => {
            Rig::parse(text, &format!("<built-in {n}>"), &overrides).map_err(anyhow::Error::new)
        }
        None => {
            let names: Vec<_> = BUILTIN_RIGS.iter().map(|(n, _)| *n).collect();
            bail!(
                "rig file {} does not exist (built-in rigs: {})",
                path.display(),
                names.join(", ")
            )
        }
    }
}

pub fn parse_overrides(set: &[String]) -> Result<Vec<Override>> {
    set.iter()
        .map(|s| Override::parse(s).map_err(anyhow::Error::msg))
        .collect()
}

/// Parse a rig's built-in text (for the demo).
pub fn builtin_rig(name: &str) -> Result<Rig> {
    let (_, text) = BUILTIN_RIGS
        .iter()
        .find(|(n, _)| *n == name)
        .with_context(|| format!("no built-in rig {name}"))?;
    Ok(Rig::parse(text, &format!("<built-in {name}>"), &[])?)
}

/// `--port` and `--interface`: the serial port or CAN interface of the
/// rig's one source of that kind, without editing the rig file (the same as
/// `--set source.NAME.port=...`).
#[derive(Args, Debug, Clone, Default)]
pub struct PortArgs {
    /// Serial port of the rig's serial source (when it has one), e.g.
    /// /dev/ttyACM0; see `rigscope ports`.
    #[arg(long, value_name = "PATH")]
    pub port: Option<String>,
    /// CAN interface of the rig's CAN source (when it has one), e.g. can1.
    #[arg(long, value_name = "IFACE")]
    pub interface: Option<String>,
}

impl PortArgs {
    /// Load the rig with `--set`, then with the port and interface laid on
    /// the one source of their kind among `picked` (the `--source` names;
    /// all sources when empty).
    pub fn load(&self, rig: &RigArgs, picked: &[String]) -> Result<Rig> {
        let loaded = rig.load()?;
        let wanted = [
            ("--port", "serial", "port", &self.port),
            ("--interface", "can", "interface", &self.interface),
        ];
        let mut set = rig.set.clone();
        for (flag, kind, key, value) in wanted {
            let Some(value) = value else { continue };
            let name = one_source(&loaded, picked, flag, kind)?;
            set.push(format!(
                "source.{name}.{key}={}",
                serde_json::to_string(value)?
            ));
        }
        match set.len() == rig.set.len() {
            true => Ok(loaded),
            false => load_rig(&rig.rig, &set),
        }
    }
}

/// The name of the rig's one source of `kind` ("serial", "can") among
/// `picked`, or an error naming the sources there are.
fn one_source(rig: &Rig, picked: &[String], flag: &str, kind: &str) -> Result<String> {
    let considered: Vec<&rigscope::rig::SourceSpec> = rig
        .sources
        .iter()
        .filter(|s| picked.is_empty() || picked.contains(&s.name))
        .collect();
    let of_kind: Vec<&str> = considered
        .iter()
        .filter(|s| source_kind(&s.kind) == kind)
        .map(|s| s.name.as_str())
        .collect();
    match of_kind.as_slice() {
        [one] => Ok(one.to_string()),
        [] => {
            let all: Vec<String> = considered
                .iter()
                .map(|s| format!("{} ({})", s.name, source_kind(&s.kind)))
                .collect();
            bail!(
                "{flag}: {} has no {kind} source{} (sources: {})",
                rig.origin,
                if picked.is_empty() {
                    ""
                } else {
                    " among --source"
                },
                if all.is_empty() {
                    "none".to_string()
                } else {
                    all.join(", ")
                }
            )
        }
        several => bail!(
            "{flag}: {} has {} {kind} sources ({}): pick one with --source NAME, or set it \
             with --set source.NAME.{}=...",
            rig.origin,
            several.len(),
            several.join(", "),
            if kind == "can" { "interface" } else { "port" }
        ),
    }
}

/// The rig-file word for a source's kind.
pub fn source_kind(kind: &rigscope::rig::SourceKind) -> &'static str {
    use rigscope::rig::SourceKind;
    match kind {
        SourceKind::Serial { .. } => "serial",
        SourceKind::Can { .. } => "can",
        SourceKind::File { .. } => "file",
        SourceKind::Sim { .. } => "sim",
    }
}
