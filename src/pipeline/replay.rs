//! A recording played back through the pipeline: at a multiple of real time
//! or as fast as possible, optionally a time slice of it.

use super::{BoxFuture, PipelineError, Source, SourceReport};
use crate::acquire::{Overflow, SourceOutput, Stop};
use crate::recording::{ChannelGroup, Event, Recording, SampleBlock};
use std::time::Duration;

/// Replay options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Times real time; None: as fast as possible.
    pub speed: Option<f64>,
    /// Slice, seconds from the recording's first sample.
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
}

pub struct ReplaySource {
    pub name: String,
    pub recording: Recording,
    pub options: ReplayOptions,
}

impl ReplaySource {
    /// First sample time in the recording (ns).
    pub fn first_ns(&self) -> Option<i64> {
        self.recording
            .blocks
            .iter()
            .filter_map(|b| b.t_source_ns.first().copied())
            .min()
    }
}

/// Keep the rows of `b` with `lo <= t < hi`; None when none remain.
fn slice(b: &SampleBlock, lo: i64, hi: i64) -> Option<SampleBlock> {
    let rows = b.rows();
    let channels = b.values.len().checked_div(rows).unwrap_or(0);
    let keep: Vec<usize> = (0..rows)
        .filter(|&k| (lo..hi).contains(&b.t_source_ns[k]))
        .collect();
    let first = *keep.first()?;
    if keep.len() == rows {
        return Some(b.clone());
    }
    let mut out = SampleBlock::new(b.group, b.first_seq + first as u64, b.t_host_ns);
    for &k in &keep {
        out.push_row(
            b.t_source_ns[k],
            &b.values[k * channels..(k + 1) * channels],
        );
    }
    Some(out)
}

enum Item {
    Block(SampleBlock),
    Event(Event),
}

impl Source for ReplaySource {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        self.recording.groups.clone()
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
            let t0 = self.first_ns().unwrap_or(0);
            let lo = self
                .options
                .from_s
                .map_or(i64::MIN, |s| t0 + (s * 1e9) as i64);
            let hi = self
                .options
                .to_s
                .map_or(i64::MAX, |s| t0 + (s * 1e9) as i64);
            let mut items: Vec<(i64, Item)> = Vec::new();
            for b in &self.recording.blocks {
                if let Some(mut s) = slice(b, lo, hi) {
                    s.group += group_base;
                    items.push((s.t_source_ns[0], Item::Block(s)));
                }
            }
            for e in &self.recording.events {
                if (lo..hi).contains(&e.t_ns) {
                    let mut e = e.clone();
                    e.group = e.group.map(|g| g + group_base);
                    items.push((e.t_ns, Item::Event(e)));
                }
            }
            // Stable: blocks before events at the same time, file order kept.
            items.sort_by_key(|(t, _)| *t);
            let start = tokio::time::Instant::now();
            let origin = lo.max(t0);
            let mut report = SourceReport {
                name: self.name.clone(),
                ..Default::default()
            };
            for (t, item) in items {
                if stop.is_stopped() {
                    break;
                }
                if let Some(speed) = self.options.speed {
                    let due = (t - origin).max(0) as f64 / 1e9 / speed;
                    tokio::time::sleep_until(start + Duration::from_secs_f64(due)).await;
                }
                let sent = match item {
                    Item::Block(b) => {
                        report.rows += b.rows() as u64;
                        out.block(b).await
                    }
                    Item::Event(e) => out.event(e).await,
                };
                if sent.is_err() {
                    break;
                }
            }
            report.blocks = out.sent_blocks;
            Ok(report)
        })
    }
}
