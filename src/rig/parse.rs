//! From TOML text (plus overrides) to a checked [`Rig`](super::Rig).
//! CONTRACT STUB: implemented by the rig-parser work.

use super::{Override, Rig};
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("cannot read rig file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Todo(String),
}

pub(super) fn parse_rig(
    _text: &str,
    _origin: &str,
    _overrides: &[Override],
) -> Result<Rig, RigError> {
    Err(RigError::Todo("rig parsing not written yet".into()))
}

pub(super) fn numeric_value(_rig: &Rig, _key: &str) -> Option<f64> {
    None
}

pub(super) fn numeric_keys(_rig: &Rig) -> Vec<String> {
    Vec::new()
}
