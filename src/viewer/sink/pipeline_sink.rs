//! The live view as the pipeline sees it: [`RerunSink`]'s [`Sink`]
//! methods and the error they return. It checks each block against the
//! view's groups and hands it on to the sink's batching; it must not
//! know about the other sinks.

use super::*;

/// What goes wrong in the live-view sink.
#[derive(Debug, thiserror::Error)]
pub enum RerunSinkError {
    #[error("sample block for group {group}, but the view has {groups} group(s)")]
    UnknownGroup { group: u16, groups: usize },

    #[error(
        "sample block for group {group} has {rows} rows and {values} values, not a multiple of its {channels} channel(s)"
    )]
    BlockShape {
        group: u16,
        rows: usize,
        channels: usize,
        values: usize,
    },

    #[error("finishing the live view")]
    Finish(#[source] ViewerError),

    /// Rerun's own error, as text: the worker keeps only its message.
    #[error("writing the live view {}: {error}", path.display())]
    File { path: PathBuf, error: String },
}

impl Sink for RerunSink {
    type Error = RerunSinkError;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RerunSinkError> {
        let g = usize::from(block.group);
        if g >= self.groups.len() {
            return Err(RerunSinkError::UnknownGroup {
                group: block.group,
                groups: self.groups.len(),
            });
        }
        let channels = self.groups[g].channels.len();
        if block.rows() == 0 || block.values.len() != block.rows() * channels {
            return Err(RerunSinkError::BlockShape {
                group: block.group,
                rows: block.rows(),
                channels,
                values: block.values.len(),
            });
        }
        self.stats.blocks += 1;
        self.stats.samples_in += block.values.len() as u64;
        self.check_sequence(block);
        self.log_labels(block);
        self.adapt_to_queue();
        self.add_block(block, channels);
        let (first, last) = (block.t_source_ns[0], block.t_source_ns[block.rows() - 1]);
        let start = *self.batch_start_ns.get_or_insert(first);
        if last - start >= self.batch_ns {
            self.flush_pending();
        }
        Ok(())
    }

    fn write_event(&mut self, event: &Event) -> Result<(), RerunSinkError> {
        self.stats.events += 1;
        let level = match event.kind {
            EventKind::Drop | EventKind::Gap => TextLogLevel::WARN,
            EventKind::ParseError => TextLogLevel::ERROR,
            EventKind::Reconnect => TextLogLevel::WARN,
            EventKind::Info if event.message.contains("fell behind") => TextLogLevel::WARN,
            EventKind::Info => TextLogLevel::INFO,
        };
        let group = event
            .group
            .and_then(|g| self.groups.get(usize::from(g)))
            .map(|g| format!("[{}] ", g.name))
            .unwrap_or_default();
        let count = if event.count > 1 {
            format!(" ({} samples)", event.count)
        } else {
            String::new()
        };
        let text = format!(
            "{group}{}: {}{count}",
            event.kind.proto_name(),
            event.message
        );
        self.text(event.t_ns, level, text);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<String, RerunSinkError> {
        let done = self.finish_view().map_err(RerunSinkError::Finish)?;
        match (&done.first_error, &done.file) {
            // A file that could not be written is an error; a viewer that
            // went away is not (the recording is elsewhere).
            (Some(error), Some(path)) => Err(RerunSinkError::File {
                path: path.clone(),
                error: error.clone(),
            }),
            _ => Ok(done.summary()),
        }
    }
}
