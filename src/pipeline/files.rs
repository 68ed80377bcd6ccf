//! File-backed sources: recorded data read through the same decoders as
//! live data, paced at real time or as fast as possible. The readers come
//! from the edge (the CLI opens the paths).

use super::sim::now_ns;
use super::{Feed, PipelineError, Source, SourceReport, SourceRun};
use crate::acquire::Overflow;
use crate::acquire::wav::WavDecoder;
use crate::recording::ChannelGroup;
use crate::rig::Pacing;
use std::io::Read;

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

    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let mut this = *self;
            let rate = this.decoder.rate_hz();
            let rows = ((rate / 20.0).round() as usize).clamp(1, 8192);
            if this.pacing == Pacing::Realtime {
                feed.pace(1.0).origin(0);
            }
            let mut report = SourceReport::named(&this.name);
            'read: while !feed.is_stopped() {
                let block = this
                    .decoder
                    .next_block(feed.group_base, rows, this.t0_ns, now_ns())
                    .map_err(|e| PipelineError::source(&this.name, e))?;
                for event in this.decoder.take_events() {
                    if !feed.event(event).await {
                        break 'read;
                    }
                }
                let Some(block) = block else { break };
                // Due when its last frame is: the source time of its end.
                let end_ns = ((block.first_seq + block.rows() as u64) as f64 / rate * 1e9) as i64;
                if !feed.due(end_ns).await {
                    break;
                }
                report.rows += block.rows() as u64;
                if !feed.block(block, None).await {
                    break;
                }
            }
            for event in this.decoder.take_events() {
                let _ = feed.event(event).await;
            }
            report.input = this.decoder.input().clone();
            report.input.format = "wav".into();
            report.input.read = report.rows;
            Ok(report)
        })
    }
}

/// A delimited text file with a time column (CSV), decoded by the same
/// line decoder as serial boards.
pub struct CsvSource<R: Read + Send + 'static> {
    pub name: String,
    pub reader: R,
    pub decoder: crate::acquire::serial::LineDecoder,
    pub group: ChannelGroup,
    pub pacing: Pacing,
}

/// Collects decoded rows into blocks of one group.
struct Blocks {
    group: u16,
    rows: usize,
    next_seq: u64,
    /// Time of the last row (stamps the parse-error events).
    last_t_ns: i64,
    done: Vec<crate::recording::SampleBlock>,
    open: Option<crate::recording::SampleBlock>,
}

impl crate::acquire::serial::RowSink for Blocks {
    fn row(&mut self, row: crate::acquire::serial::Row<'_>) {
        let block = self.open.get_or_insert_with(|| {
            crate::recording::SampleBlock::new(self.group, self.next_seq, row.t_host_ns)
        });
        let t = row.t_device_ns.unwrap_or(row.t_host_ns);
        block.push_row(t, row.values);
        self.last_t_ns = t;
        self.next_seq += 1;
        if block.rows() >= self.rows {
            self.done.extend(self.open.take());
        }
    }
}

impl<R: Read + Send + 'static> Source for CsvSource<R> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        vec![self.group.clone()]
    }

    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let mut this = *self;
            let group_base = feed.group_base;
            let fail = |e: &dyn std::fmt::Display| PipelineError::source(&this.name, e);
            let mut sink = Blocks {
                group: group_base,
                rows: 1000,
                next_seq: 0,
                last_t_ns: 0,
                done: Vec::new(),
                open: None,
            };
            let mut buf = vec![0u8; 64 * 1024];
            let mut report = SourceReport::named(&this.name);
            if this.pacing == Pacing::Realtime {
                // From the first row's time: each block is due at its last.
                feed.pace(1.0);
            }
            let stream = this.decoder.stream().to_string();
            // Rejected lines written as events so far (their counts).
            let mut reported = 0u64;
            'read: while !feed.is_stopped() {
                let n = this.reader.read(&mut buf).map_err(|e| fail(&e))?;
                if n == 0 {
                    this.decoder
                        .finish(now_ns(), &mut sink)
                        .map_err(|e| fail(&e))?;
                    sink.done.extend(sink.open.take());
                } else {
                    this.decoder
                        .feed(&buf[..n], now_ns(), &mut sink)
                        .map_err(|e| fail(&e))?;
                }
                for item in this.decoder.take_rejected() {
                    if reported >= crate::acquire::serial::MAX_PENDING_REJECTS as u64 {
                        break;
                    }
                    reported += 1;
                    let event = parse_error(sink.last_t_ns, group_base, 1, &stream, &item);
                    if !feed.event(event).await {
                        break 'read;
                    }
                }
                for block in std::mem::take(&mut sink.done) {
                    let due_ns = block.t_source_ns.last().copied();
                    if !feed.block(block, due_ns).await {
                        break 'read;
                    }
                }
                if n == 0 {
                    break;
                }
            }
            let s = this.decoder.stats();
            let unreported = s.error_lines().saturating_sub(reported);
            if unreported > 0 {
                let event = crate::recording::Event {
                    t_ns: sink.last_t_ns,
                    kind: crate::recording::EventKind::ParseError,
                    group: Some(group_base),
                    count: unreported,
                    message: format!(
                        "{stream}: {unreported} more lines skipped (field count, UTF-8, length, \
                         time or values; only the first {} are written one by one)",
                        crate::acquire::serial::MAX_PENDING_REJECTS
                    ),
                };
                let _ = feed.event(event).await;
            }
            report.input.format = "csv".into();
            report.input.read = s.lines_ok + s.error_lines();
            report.input.rejected = s.error_lines();
            report.input.first_rejected = this.decoder.first_rejected().cloned();
            report.detail = format!(
                "; {} lines, {} bad lines, {} lines with a bad time, {} lines with bad values",
                s.lines_ok,
                s.bad_lines(),
                s.bad_time,
                s.lines_with_value_errors
            );
            report.input = crate::acquire::report::InputReport {
                format: "csv".into(),
                ..this.decoder.input_report()
            };
            Ok(report)
        })
    }
}

/// A `ParseError` event for one rejected line of `stream`.
fn parse_error(
    t_ns: i64,
    group: u16,
    count: u64,
    stream: &str,
    item: &crate::acquire::report::RejectedItem,
) -> crate::recording::Event {
    crate::recording::Event {
        t_ns,
        kind: crate::recording::EventKind::ParseError,
        group: Some(group),
        count,
        message: format!(
            "{stream} {}: {}: \"{}\"",
            item.location, item.reason, item.excerpt
        ),
    }
}

/// A serial board as a source.
pub struct SerialSource {
    pub spec: crate::rig::SourceSpec,
    pub channels: Vec<crate::rig::Channel>,
}

impl Source for SerialSource {
    fn name(&self) -> String {
        self.spec.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        vec![crate::acquire::serial::channel_group(
            &self.spec,
            &self.channels,
        )]
    }

    fn overflow(&self) -> Overflow {
        Overflow::DropAndCount
    }

    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let name = self.spec.name.clone();
            let stats = crate::acquire::serial::run_serial_source(
                &self.spec,
                &self.channels,
                feed.group_base,
                &mut feed.out,
                feed.stop,
            )
            .await
            .map_err(|e| PipelineError::source(&name, e))?;
            let l = &stats.lines;
            // Rows, blocks and drops are the output's (the runner's
            // ledger): the decoded rows include dropped ones.
            Ok(SourceReport {
                name,
                detail: format!(
                    "; {} lines, {} bad lines, {} reconnects",
                    l.lines_ok,
                    l.bad_lines(),
                    stats.reconnects
                ),
                ..Default::default()
            })
        })
    }
}
