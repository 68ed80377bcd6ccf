//! The live view: a [`pipeline::Sink`](crate::pipeline::Sink) that streams
//! sample blocks and events to the Rerun viewer (spawned, already running,
//! or an `.rrd` file), with derived channels, rolling spectra, overlays of
//! a model, parameter estimates and a default layout.
//!
//! It owns the translation from rigscope's sample model to Rerun entities
//! (`layout`), the pure helpers that make a live view affordable
//! (`decimate`, `spectrum`, `derived`, `plot`, `frfplot`, `loopplot`) and the Rerun
//! edge (`sink`, `worker`). A viewer (spawn, connect) is a lossy consumer:
//! it must never hold up the recording, so every send goes through a
//! bounded queue that drops and counts, and `finish` gives up on a viewer
//! that stopped answering after a timeout. A saved view (`.rrd`) is
//! lossless: it holds every sample, and the pipeline waits for it as for
//! a file. It must not write MCAP or talk to devices.

mod bench;
pub mod decimate;
pub mod derived;
pub mod frfplot;
pub mod layout;
pub mod loopplot;
pub mod plot;
#[cfg(test)]
pub(crate) mod readback;
mod sink;
pub mod spectrum;
#[cfg(test)]
mod tests;
mod worker;

pub use bench::bench_sink;
pub use decimate::{Decimation, decimate_min_max};
pub use sink::{
    Finished, FlushOutcome, RerunSink, RerunSinkError, ViewStats, ViewerHandle, ViewerOptions,
    step_color,
};

use crate::pipeline::{SinkPolicy, SinkSpec};
use crate::recording::ChannelGroup;
use std::path::PathBuf;
use std::str::FromStr;

/// The live view ready for the pipeline: a [`SinkSpec`] (lossy for a
/// viewer, lossless for a saved view), the handle
/// for overlays and parameters, and what to tell the user (e.g. where the
/// fallback `.rrd` went when no viewer could be started).
pub struct LiveView {
    pub spec: SinkSpec,
    pub handle: ViewerHandle,
    pub notice: Option<String>,
}

/// Open the live view of `groups` (in the pipeline's group order, i.e.
/// [`pipeline::all_groups`](crate::pipeline::all_groups)) on `target`.
pub fn live_view(
    groups: &[ChannelGroup],
    target: &ViewerTarget,
    options: &ViewerOptions,
) -> Result<LiveView, ViewerError> {
    let sink = RerunSink::new(groups, target, options)?;
    let handle = sink.handle();
    let notice = sink.notice().map(str::to_string);
    let lossless = sink.is_lossless();
    Ok(LiveView {
        spec: SinkSpec {
            name: "rerun".to_string(),
            policy: if lossless {
                SinkPolicy::Lossless
            } else {
                SinkPolicy::Lossy
            },
            sink: Box::new(sink),
        },
        handle,
        notice,
    })
}

/// Where the live view goes, as given by `--viewer`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ViewerTarget {
    /// Start a local viewer (the `rerun` executable); without one, save to
    /// [`ViewerOptions::fallback_rrd`] and say how to open it.
    Spawn,
    /// A viewer that is already running; `None`: rerun's default
    /// ([`DEFAULT_CONNECT_URL`]).
    Connect(Option<String>),
    /// An `.rrd` file.
    Save(PathBuf),
    /// In memory, for tests.
    Memory,
}

/// Where `connect` goes without a URL: the viewer's default gRPC proxy.
pub const DEFAULT_CONNECT_URL: &str = rerun::DEFAULT_CONNECT_URL;

/// The spellings `--viewer` accepts.
pub const VIEWER_SPELLINGS: &str = "spawn | connect | connect=URL | save=FILE.rrd | none";

impl ViewerTarget {
    /// Parse `--viewer`: `none` is `Ok(None)`.
    pub fn parse(s: &str) -> Result<Option<Self>, ViewerError> {
        if s.trim() == "none" {
            return Ok(None);
        }
        s.parse().map(Some)
    }
}

impl FromStr for ViewerTarget {
    type Err = ViewerError;

    /// `spawn`, `connect`, `connect=URL`, `save=FILE.rrd` (`none` is not a
    /// target: see [`ViewerTarget::parse`]).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| ViewerError::BadTarget {
            given: s.to_string(),
            reason: reason.to_string(),
        };
        let (word, arg) = match s.trim().split_once('=') {
            Some((w, a)) => (w.trim(), Some(a.trim())),
            None => (s.trim(), None),
        };
        match (word, arg) {
            ("spawn", None) => Ok(ViewerTarget::Spawn),
            ("connect", None) => Ok(ViewerTarget::Connect(None)),
            ("connect", Some(url)) if !url.is_empty() => {
                if !(url.starts_with("rerun://")
                    || url.starts_with("rerun+http://")
                    || url.starts_with("rerun+https://"))
                {
                    return Err(bad(&format!(
                        "a viewer URL looks like {DEFAULT_CONNECT_URL}"
                    )));
                }
                Ok(ViewerTarget::Connect(Some(url.to_string())))
            }
            ("save", Some(path)) if !path.is_empty() => {
                if !path.ends_with(".rrd") {
                    return Err(bad("the file must end in .rrd"));
                }
                Ok(ViewerTarget::Save(PathBuf::from(path)))
            }
            ("connect" | "save", _) => Err(bad("missing value after '='")),
            ("none", _) => Err(bad("'none' means no viewer; use ViewerTarget::parse")),
            _ => Err(bad("unknown viewer")),
        }
    }
}

/// Errors of the live view.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    #[error("--viewer {given:?}: {reason}; accepted: {VIEWER_SPELLINGS}")]
    BadTarget { given: String, reason: String },

    #[error("{} already exists; pass --force to overwrite it", path.display())]
    Exists { path: PathBuf },

    #[error("starting the Rerun viewer: {0}")]
    Spawn(#[from] rerun::SpawnError),

    #[error("Rerun: {0}")]
    Rerun(#[from] rerun::RecordingStreamError),

    #[error("sending to Rerun: {0}")]
    Send(String),

    #[error("no channel {channel:?} in the live view; channels: {known}")]
    UnknownChannel { channel: String, known: String },

    #[error(
        "overlay of {channel:?}: {times} timestamps, {model} model and {measured} measured values"
    )]
    OverlayShape {
        channel: String,
        times: usize,
        model: usize,
        measured: usize,
    },

    #[error("the Rerun worker thread stopped unexpectedly")]
    WorkerGone,
}

#[cfg(test)]
mod target_tests {
    use super::*;

    #[test]
    fn parses_every_spelling() {
        assert_eq!(ViewerTarget::parse("none").unwrap(), None);
        assert_eq!(
            ViewerTarget::parse("spawn").unwrap(),
            Some(ViewerTarget::Spawn)
        );
        assert_eq!(
            "connect".parse::<ViewerTarget>().unwrap(),
            ViewerTarget::Connect(None)
        );
        assert_eq!(
            "connect=rerun+http://10.0.0.2:9876/proxy"
                .parse::<ViewerTarget>()
                .unwrap(),
            ViewerTarget::Connect(Some("rerun+http://10.0.0.2:9876/proxy".into()))
        );
        assert_eq!(
            "save=/tmp/x.rrd".parse::<ViewerTarget>().unwrap(),
            ViewerTarget::Save("/tmp/x.rrd".into())
        );
    }

    #[test]
    fn errors_list_what_is_accepted() {
        for bad in [
            "sapwn",
            "save=",
            "save=x.mcap",
            "connect=localhost:9876",
            "none=1",
            "",
        ] {
            let e = ViewerTarget::parse(bad).unwrap_err().to_string();
            assert!(e.contains(VIEWER_SPELLINGS), "{bad}: {e}");
        }
        let e = ViewerTarget::parse("save=x.mcap").unwrap_err().to_string();
        assert!(e.contains(".rrd"), "{e}");
    }
}
