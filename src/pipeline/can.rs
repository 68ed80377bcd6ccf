//! CAN frames (a candump log or a live socket) as a pipeline source,
//! decoded by the rig's DBC or inline signals.

use super::{Feed, PipelineError, Source, SourceReport, SourceRun};
use crate::acquire::Overflow;
use crate::acquire::can::{CanDecoder, CanRunConfig, FrameSource, run_can_source};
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

    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let CanSource {
                name,
                frames,
                mut decoder,
                realtime,
                ..
            } = *self;
            let cfg = CanRunConfig {
                first_group: feed.group_base,
                realtime,
                ..CanRunConfig::default()
            };
            let stats = run_can_source(frames, &mut decoder, &mut feed.out, feed.stop, &cfg)
                .await
                .map_err(|e| PipelineError::source(&name, e))?;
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
            // Rows, blocks and drops come from the output (the runner); the
            // loop runs on the runner's blocking thread, so its reads
            // (up to ~50 ms on a socket) never hold up the runtime.
            Ok(SourceReport {
                name,
                detail,
                input: stats.input.clone(),
                ..Default::default()
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::Stop;
    use crate::acquire::can::decode::tests::{FIXTURE_DBC, all_fixture_channels};
    use crate::acquire::can::{CandumpFile, NextFrame, SourceError};
    use crate::pipeline::{PipelineReport, run};
    use std::sync::mpsc as std_mpsc;
    use std::time::Duration;

    const FIXTURE_LOG: &str = include_str!("../../tests/data/can/rig.log");

    /// A bus that blocks in its reads, as a socket does (up to ~50 ms),
    /// and has no frames until a task on the runtime lets them through.
    struct BlockingBus {
        frames: CandumpFile<&'static [u8]>,
        reading: Option<tokio::sync::oneshot::Sender<()>>,
        open: std_mpsc::Receiver<()>,
        opened: bool,
        idle_reads: u32,
    }

    impl FrameSource for BlockingBus {
        fn next_frame(&mut self) -> Result<NextFrame, SourceError> {
            if let Some(tx) = self.reading.take() {
                let _ = tx.send(());
            }
            if !self.opened {
                match self.open.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) => self.opened = true,
                    // A guard against a hang: give up after ~2 s of reads.
                    Err(_) if self.idle_reads >= 40 => return Ok(NextFrame::End),
                    Err(_) => {
                        self.idle_reads += 1;
                        return Ok(NextFrame::Idle);
                    }
                }
            }
            self.frames.next_frame()
        }
    }

    /// Before: the CAN loop read the bus inside its async task, so on a
    /// runtime with one worker nothing else ran while it waited (here: the
    /// task that lets the frames through never ran, and none arrived).
    #[test]
    fn blocking_bus_reads_do_not_stall_the_runtime() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let report: PipelineReport = rt.block_on(async {
            let (reading_tx, reading_rx) = tokio::sync::oneshot::channel();
            let (open_tx, open_rx) = std_mpsc::channel();
            tokio::spawn(async move {
                let _ = reading_rx.await;
                let _ = open_tx.send(());
            });
            let source: Box<dyn crate::pipeline::Source> = Box::new(CanSource {
                name: "bus".into(),
                frames: BlockingBus {
                    frames: CandumpFile::new(FIXTURE_LOG.as_bytes(), "rig.log"),
                    reading: Some(reading_tx),
                    open: open_rx,
                    opened: false,
                    idle_reads: 0,
                },
                decoder: CanDecoder::new("can", &all_fixture_channels(), Some(FIXTURE_DBC))
                    .unwrap(),
                overflow: Overflow::Wait,
                realtime: false,
            });
            let (stop_tx, stop) = Stop::new();
            run(vec![source], Vec::new(), stop_tx, stop, Default::default())
                .await
                .unwrap()
        });
        let r = &report.sources[0];
        assert!(r.detail.starts_with("; 108 frames"), "{r:?}");
        assert!(r.rows > 0, "{r:?}");
    }
}
