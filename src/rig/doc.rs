//! The raw rig document: TOML values with the origin of each, and `--set`
//! overrides. Owned by the rig parser; nothing here knows key meanings.

use std::fmt;

/// Where a value came from, for error messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// A position in a rig file (1-based line and column).
    File {
        origin: String,
        line: usize,
        column: usize,
    },
    /// A `--set key=value` command-line argument.
    Override { argument: String },
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::File {
                origin,
                line,
                column,
            } => write!(f, "{origin}:{line}:{column}"),
            Origin::Override { argument } => write!(f, "--set {argument}"),
        }
    }
}

/// One `--set key=value` override: a dotted key and a TOML value text.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// Dotted key, e.g. `harvester.bl_tm`.
    pub key: String,
    /// The value as TOML text, e.g. `86.8` or `"direct"`.
    pub value: String,
}

impl Override {
    /// Parse `key=value` as given on the command line. A value that is not
    /// valid TOML (a bare word such as `direct`) is taken as a string.
    pub fn parse(argument: &str) -> Result<Override, String> {
        let (key, value) = argument.split_once('=').ok_or_else(|| {
            format!("--set {argument}: expected key=value, e.g. harvester.bl_tm=86.8")
        })?;
        let key = key.trim();
        if key.is_empty() {
            return Err(format!("--set {argument}: the key before '=' is empty"));
        }
        Ok(Override {
            key: key.to_string(),
            value: value.trim().to_string(),
        })
    }

    /// A numeric override, as identification uses.
    pub fn number(key: &str, value: f64) -> Override {
        Override {
            key: key.to_string(),
            value: format!("{value:?}"),
        }
    }
}
