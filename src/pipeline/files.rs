//! File-backed sources: recorded data read through the same decoders as
//! live data, paced at real time or as fast as possible. The readers come
//! from the edge (the CLI opens the paths).

use super::sim::now_ns;
use super::{BoxFuture, PipelineError, Source, SourceReport};
use crate::acquire::wav::WavDecoder;
use crate::acquire::{Overflow, SourceOutput, Stop};
use crate::recording::ChannelGroup;
use crate::rig::Pacing;
use std::io::Read;
use std::time::Duration;

/// A WAV file as a source.
pub struct WavSource<R: Read + Send + 'static> {
    pub name: String,
    pub decoder: WavDecoder<R>,
    pub pacing: Pacing,
    /// Timestamp of frame 0, ns.
    pub t0_ns: i64,
}

impl<R: Read + Send + 'static> Source for WavSource<R> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        vec![self.decoder.group().clone()]
    }

    fn overflow(&self) -> Overflow {
        Overflow::Wait
    }

    fn run(
        self: Box<Self>,
        group_base: u16,
        mut out: SourceOutput,
        stop: Stop,
    ) -> BoxFuture<Result<SourceReport, PipelineError>> {
        Box::pin(async move {
            let mut this = *self;
            let rate = this.decoder.rate_hz();
            let rows = ((rate / 20.0).round() as usize).clamp(1, 8192);
            let start = tokio::time::Instant::now();
            let mut report = SourceReport {
                name: this.name.clone(),
                ..Default::default()
            };
            loop {
                if stop.is_stopped() {
                    break;
                }
                let block = this
                    .decoder
                    .next_block(group_base, rows, this.t0_ns, now_ns())
                    .map_err(|e| PipelineError::Source {
                        name: this.name.clone(),
                        message: e.to_string(),
                    })?;
                let Some(block) = block else { break };
                if this.pacing == Pacing::Realtime {
                    let due = (block.first_seq + block.rows() as u64) as f64 / rate;
                    tokio::time::sleep_until(start + Duration::from_secs_f64(due)).await;
                }
                report.rows += block.rows() as u64;
                if out.block(block).await.is_err() {
                    break;
                }
            }
            report.blocks = out.sent_blocks;
            Ok(report)
        })
    }
}
