//! The sinks a session adds that are not a view or a fit: the MCAP
//! recording (its metadata from the rig, the span of its data and, after
//! a live fit, the fit's result in its metadata) and the counter a replay
//! with nowhere to go plays into. Each says in its summary what it did. It owns their
//! wiring; the MCAP encoding is `recording`'s.

use crate::pipeline::live_fit::LiveFitShared;
use crate::pipeline::{Sink, SinkSpec};
use crate::recording::{
    ChannelGroup, Event, META_IDENTIFICATION, RecordingError, RecordingFile, RecordingMeta,
    RecordingOptions, SampleBlock, create_recording,
};
use crate::rig::Rig;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// How long a finishing recording waits for a live fit's last estimate.
const FINAL_FIT_WAIT: std::time::Duration = std::time::Duration::from_secs(120);

/// The time span of the samples a sink was given (source time).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Span {
    first_ns: Option<i64>,
    last_ns: Option<i64>,
}

impl Span {
    fn add(&mut self, block: &SampleBlock) {
        let (Some(&a), Some(&b)) = (block.t_source_ns.first(), block.t_source_ns.last()) else {
            return;
        };
        self.first_ns = Some(self.first_ns.map_or(a, |f| f.min(a)));
        self.last_ns = Some(self.last_ns.map_or(b, |l| l.max(b)));
    }

    /// "12.345 s", from the first sample to the last.
    fn describe(&self) -> String {
        match (self.first_ns, self.last_ns) {
            (Some(a), Some(b)) => format!("{:.3} s", b.saturating_sub(a) as f64 * 1e-9),
            _ => "no samples".into(),
        }
    }
}

/// What goes into every recording's metadata. The rig stored is the
/// effective one: the file with the `--set` overrides written in
/// (`Rig::effective_toml`), so a replay or an identification of the
/// recording uses the parameters it was made with. The overrides are also
/// listed: `extra.overrides` (space-joined, as before) and
/// `extra.overrides_json` (a JSON array of `key=value` strings, which
/// survives spaces in values). Should the overrides not write back, the
/// file as read is stored, `extra.rig_overrides_applied` says `false` with
/// the reason, and a warning says so.
pub fn recording_meta(rig: &Rig, extra: BTreeMap<String, String>) -> RecordingMeta {
    let mut extra = extra;
    let mut rig_toml = rig.text.clone();
    if !rig.overrides.is_empty() {
        let sets: Vec<String> = rig.overrides.iter().map(|o| o.argument()).collect();
        extra.insert("overrides".into(), sets.join(" "));
        extra.insert(
            "overrides_json".into(),
            serde_json::Value::from(sets).to_string(),
        );
        match rig.effective_toml() {
            Ok(text) => {
                rig_toml = text;
                extra.insert("rig_overrides_applied".into(), "true".into());
            }
            Err(e) => {
                eprintln!(
                    "warning: the recording stores the rig file as read, without the --set \
                     overrides: {e}"
                );
                extra.insert("rig_overrides_applied".into(), format!("false: {e}"));
            }
        }
    }
    extra.insert("rig_origin".into(), rig.origin.clone());
    RecordingMeta {
        rig_toml,
        rig_name: rig.name.clone(),
        rigscope_version: env!("CARGO_PKG_VERSION").to_string(),
        command_line: std::env::args().collect(),
        start_time_ns: crate::pipeline::sim::now_ns(),
        extra,
    }
}

/// The MCAP recording at `path` of `groups` (`force`: an existing file is
/// replaced when it finishes), lossless; with `fit`, the live fit's result
/// goes into its metadata (`rigscope.identification`) when it finishes.
pub fn mcap_sink(
    path: &Path,
    force: bool,
    groups: &[ChannelGroup],
    meta: &RecordingMeta,
    options: RecordingOptions,
    fit: Option<Arc<LiveFitShared>>,
) -> Result<SinkSpec, RecordingError> {
    let file = create_recording(path, force, groups, meta, options)?;
    Ok(SinkSpec::lossless(
        path.display().to_string(),
        McapSink {
            file,
            span: Span::default(),
            fit,
        },
    ))
}

/// An MCAP recording being written; see [`mcap_sink`].
pub struct McapSink {
    file: RecordingFile,
    span: Span,
    fit: Option<Arc<LiveFitShared>>,
}

impl Sink for McapSink {
    type Error = RecordingError;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        self.span.add(block);
        Sink::write_block(&mut self.file, block)
    }

    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError> {
        Sink::write_event(&mut self.file, event)
    }

    fn finish(self: Box<Self>) -> Result<String, RecordingError> {
        let McapSink {
            mut file,
            span,
            fit,
        } = *self;
        if let Some(fit) = fit {
            if !fit.wait_done(FINAL_FIT_WAIT) {
                eprintln!(
                    "live identification still running: its last estimate is not in the recording"
                );
            }
            file.write_metadata(META_IDENTIFICATION, fit.metadata())?;
        }
        let done = file.finish()?;
        Ok(format!(
            "wrote recording {}: {} rows ({} of data), {} samples, {} events, {} bytes",
            done.path.display(),
            done.stats.rows_written,
            span.describe(),
            done.stats.samples_written,
            done.stats.events,
            done.stats.bytes
        ))
    }

    fn partial_file(&self) -> Option<&Path> {
        Some(self.file.partial_path())
    }
}

/// A sink that only counts; its summary says what `file` played.
struct Count {
    file: String,
    rows: u64,
    blocks: u64,
    events: u64,
    span: Span,
}

impl Sink for Count {
    type Error = std::convert::Infallible;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Self::Error> {
        self.rows += block.rows() as u64;
        self.blocks += 1;
        self.span.add(block);
        Ok(())
    }

    fn write_event(&mut self, _event: &Event) -> Result<(), Self::Error> {
        self.events += 1;
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<String, Self::Error> {
        Ok(format!(
            "played {}: {} rows ({} of data) in {} blocks, {} events",
            self.file,
            self.rows,
            self.span.describe(),
            self.blocks,
            self.events
        ))
    }
}

/// Counts what a replay of `file` played; its summary says so (a replay
/// without `--out` writes nothing).
pub fn counting_sink(file: &Path) -> SinkSpec {
    let count = Count {
        file: file.display().to_string(),
        rows: 0,
        blocks: 0,
        events: 0,
        span: Span::default(),
    };
    SinkSpec::lossless("count", count)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_names_its_partial_file() {
        let dir = std::env::temp_dir().join(format!("rigscope-partial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let groups = [ChannelGroup {
            name: "g".into(),
            channels: vec![crate::recording::ChannelInfo::new("x", "count", "1")],
        }];
        let spec = mcap_sink(
            &path,
            true,
            &groups,
            &RecordingMeta::default(),
            RecordingOptions::default(),
            None,
        )
        .unwrap();
        let partial = crate::recording::partial_path(&path);
        assert_eq!(spec.sink.partial_file(), Some(partial.as_path()));
        assert!(counting_sink(&path).sink.partial_file().is_none());
        spec.sink.finish().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_counter_says_what_it_played() {
        let mut b = SampleBlock::new(0, 0, 0);
        b.push_row(1_000_000_000, &[1.0]);
        b.push_row(3_500_000_000, &[2.0]);
        let spec = counting_sink(Path::new("run.mcap"));
        let mut sink = spec.sink;
        sink.write_block(&b).unwrap();
        sink.write_event(&Event {
            t_ns: 0,
            kind: crate::recording::EventKind::Gap,
            group: Some(0),
            count: 1,
            message: "gap".into(),
        })
        .unwrap();
        assert_eq!(
            sink.finish().unwrap(),
            "played run.mcap: 2 rows (2.500 s of data) in 1 blocks, 1 events"
        );
    }
}
