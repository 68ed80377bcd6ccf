//! CAN frames (a candump log or a live socket) as a pipeline source,
//! decoded by the rig's DBC or inline signals.

use super::{BoxFuture, PipelineError, Source, SourceReport};
use crate::acquire::can::{CanDecoder, CanRunConfig, FrameSource, run_can_source};
use crate::acquire::{Overflow, SourceOutput, Stop};
use crate::recording::ChannelGroup;

pub struct CanSource<S: FrameSource + Send + 'static> {
    pub name: String,
    pub frames: S,
    pub decoder: CanDecoder,
    pub overflow: Overflow,
    /// Replay a log at its own pace.
    pub realtime: bool,
}

impl<S: FrameSource + Send + 'static> Source for CanSource<S> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        self.decoder.groups()
    }

    fn overflow(&self) -> Overflow {
        self.overflow
    }

    fn run(
        self: Box<Self>,
        group_base: u16,
        mut out: SourceOutput,
        stop: Stop,
    ) -> BoxFuture<Result<SourceReport, PipelineError>> {
        Box::pin(async move {
            let CanSource {
                name,
                frames,
                mut decoder,
                realtime,
                ..
            } = *self;
            let cfg = CanRunConfig {
                first_group: group_base,
                realtime,
                ..CanRunConfig::default()
            };
            let stats = run_can_source(frames, &mut decoder, &mut out, stop, &cfg)
                .await
                .map_err(|e| PipelineError::Source {
                    name: name.clone(),
                    message: e.to_string(),
                })?;
            let _ = out.finish().await;
            let mut detail = format!(
                "; {} frames, {} decoded, {} unknown-id frames, {} error frames, {} bus-off, {} bad lines, {} reconnects",
                stats.frames,
                stats.decoded,
                stats.unknown_id_frames,
                stats.error_frames,
                stats.bus_off,
                stats.bad_records,
                stats.reconnects
            );
            for (channel, n) in &stats.broken_signals {
                detail.push_str(&format!("; {channel}: {n} frames too short for its signal"));
            }
            for (signal, why) in &stats.skipped_signals {
                detail.push_str(&format!("; {signal} not recorded: {why}"));
            }
            for (channel, n) in &stats.out_of_range {
                detail.push_str(&format!("; {channel}: {n} values outside the DBC range"));
            }
            Ok(SourceReport {
                name,
                blocks: out.sent_blocks,
                rows: stats.rows - out.dropped_rows.min(stats.rows),
                dropped_rows: out.dropped_rows,
                detail,
                input: stats.input.clone(),
            })
        })
    }
}
