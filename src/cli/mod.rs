//! The command-line edge: argument structs, rig loading, output files.
//! Everything here may touch files and the terminal; the numbers come from
//! the library.

pub mod bench;
pub mod convert;
pub mod demo;
pub mod frf;
pub mod identify;
pub mod identify_view;
pub mod identify_windows;
pub mod inputs;
pub mod live;
pub mod modal;
pub mod output;
pub mod record;
pub mod recordings;
pub mod report;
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
        "thesis-2dof-bench",
        include_str!("../../rigs/thesis-2dof-bench.toml"),
    ),
    (
        "thesis-2dof-shaker",
        include_str!("../../rigs/thesis-2dof-shaker.toml"),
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
    /// thesis-2dof-bench, thesis-2dof-shaker, can-logger).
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
