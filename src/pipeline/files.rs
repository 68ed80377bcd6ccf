//! File-backed sources: recorded data read through the same decoders as
//! live data, paced at real time or as fast as possible. The readers come
//! from the edge (the CLI opens the paths).

use super::pace::Pace;
use super::sim::now_ns;
use super::{BoxFuture, PipelineError, Source, SourceReport};
use crate::acquire::wav::WavDecoder;
use crate::acquire::{Overflow, SourceOutput, Stop};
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

    fn overflow(&self) -> Overflow {
        Overflow::Wait
    }

    fn run(
        self: Box<Self>,
        group_base: u16,
        mut out: SourceOutput,
        mut stop: Stop,
    ) -> BoxFuture<Result<SourceReport, PipelineError>> {
        Box::pin(async move {
            let mut this = *self;
            let rate = this.decoder.rate_hz();
            let rows = ((rate / 20.0).round() as usize).clamp(1, 8192);
            let mut pace = Pace::new(1.0);
            pace.origin(0);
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
                for event in this.decoder.take_events() {
                    if out.event(event).await.is_err() {
                        return Ok(report);
                    }
                }
                let Some(block) = block else { break };
                let end_ns = ((block.first_seq + block.rows() as u64) as f64 / rate * 1e9) as i64;
                if this.pacing == Pacing::Realtime && !pace.until(end_ns, &mut stop).await {
                    break;
                }
                report.rows += block.rows() as u64;
                report.input = this.decoder.input().clone();
                if out.block(block).await.is_err() {
                    break;
                }
            }
            for event in this.decoder.take_events() {
                let _ = out.event(event).await;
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

    fn overflow(&self) -> Overflow {
        Overflow::Wait
    }

    fn run(
        self: Box<Self>,
        group_base: u16,
        mut out: SourceOutput,
        mut stop: Stop,
    ) -> BoxFuture<Result<SourceReport, PipelineError>> {
        Box::pin(async move {
            let mut this = *self;
            let fail = |e: &dyn std::fmt::Display| PipelineError::Source {
                name: this.name.clone(),
                message: e.to_string(),
            };
            let mut sink = Blocks {
                group: group_base,
                rows: 1000,
                next_seq: 0,
                last_t_ns: 0,
                done: Vec::new(),
                open: None,
            };
            let mut buf = vec![0u8; 64 * 1024];
            let mut report = SourceReport {
                name: this.name.clone(),
                ..Default::default()
            };
            let mut pace = Pace::new(1.0);
            let stream = this.decoder.stream().to_string();
            // Rejected lines written as events so far (their counts).
            let mut reported = 0u64;
            'read: loop {
                if stop.is_stopped() {
                    break;
                }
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
                    if out.event(event).await.is_err() {
                        return Ok(report);
                    }
                }
                for block in std::mem::take(&mut sink.done) {
                    if this.pacing == Pacing::Realtime
                        && let Some(&last) = block.t_source_ns.last()
                        && !pace
                            .origin(block.t_source_ns[0])
                            .until(last, &mut stop)
                            .await
                    {
                        break 'read;
                    }
                    report.rows += block.rows() as u64;
                    if out.block(block).await.is_err() {
                        return Ok(report);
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
                let _ = out.event(event).await;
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

    fn run(
        self: Box<Self>,
        group_base: u16,
        mut out: SourceOutput,
        stop: Stop,
    ) -> BoxFuture<Result<SourceReport, PipelineError>> {
        Box::pin(async move {
            let name = self.spec.name.clone();
            let stats = crate::acquire::serial::run_serial_source(
                &self.spec,
                &self.channels,
                group_base,
                &mut out,
                stop,
            )
            .await
            .map_err(|e| PipelineError::Source {
                name: name.clone(),
                message: e.to_string(),
            })?;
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
