//! `rigscope record --dry-run`: a sink that prints the rows the sources
//! decode, each value with its channel name and unit, and every event
//! (parse errors, drops, reconnects) as it comes, and writes no file. It
//! owns only that printing; the sources, the pacing and the closing
//! per-source counts (lines, bad lines) are the runner's, as for `record`.

use super::recordings::{conclude_inputs, run_pipeline_with_status};
use anyhow::Result;
use rigscope::pipeline::{Sink, SinkSpec, Source, all_groups};
use rigscope::recording::{ChannelGroup, Event, EventKind, RecordingError, SampleBlock};
use std::io::Write;

/// Rows printed per group and second of source time: enough to read the
/// values, few enough for a terminal at 10 kHz. Every row is counted.
const ROWS_PER_S: i64 = 10;

/// Prints rows and events to `out`; see the module comment.
pub struct DryRunSink<W> {
    out: W,
    groups: Vec<ChannelGroup>,
    /// Source time of the last row printed, per group.
    last_printed_ns: Vec<Option<i64>>,
    rows: u64,
    printed: u64,
    events: [u64; EventKind::ALL.len()],
}

impl<W: Write> DryRunSink<W> {
    pub fn new(out: W, groups: &[ChannelGroup]) -> Self {
        DryRunSink {
            out,
            groups: groups.to_vec(),
            last_printed_ns: vec![None; groups.len()],
            rows: 0,
            printed: 0,
            events: [0; EventKind::ALL.len()],
        }
    }

    fn write(&mut self, line: &str) -> Result<(), RecordingError> {
        writeln!(self.out, "{line}").map_err(stdout_error)
    }

    /// The closing line: rows seen and printed, events by kind.
    pub fn summary(&self) -> String {
        let events: Vec<String> = EventKind::ALL
            .iter()
            .zip(&self.events)
            .filter(|(_, n)| **n > 0)
            .map(|(kind, n)| format!("{n} {}", kind_name(*kind)))
            .collect();
        format!(
            "wrote nothing (dry run): {} rows decoded, {} printed; events: {}",
            self.rows,
            self.printed,
            if events.is_empty() {
                "none".to_string()
            } else {
                events.join(", ")
            }
        )
    }
}

fn stdout_error(source: std::io::Error) -> RecordingError {
    RecordingError::Io {
        path: "<stdout>".into(),
        source,
    }
}

/// The event kind as printed: `parse_error`, `drop`, ...
fn kind_name(kind: EventKind) -> String {
    kind.proto_name().to_lowercase()
}

/// One row as `GROUP  T s  NAME=VALUE UNIT  ...`.
pub fn format_row(group: &ChannelGroup, t_ns: i64, values: &[f64]) -> String {
    let mut line = format!("{}  {:.3} s", group.name, t_ns as f64 * 1e-9);
    for (channel, value) in group.channels.iter().zip(values) {
        line.push_str(&format!("  {}={value} {}", channel.name, channel.unit));
    }
    line
}

impl<W: Write> Sink for DryRunSink<W> {
    type Error = RecordingError;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        let g = usize::from(block.group);
        let Some(group) = self.groups.get(g).cloned() else {
            return Ok(());
        };
        let width = group.channels.len().max(1);
        for (k, &t_ns) in block.t_source_ns.iter().enumerate() {
            self.rows += 1;
            let due = self.last_printed_ns[g]
                .is_none_or(|last| t_ns - last >= 1_000_000_000 / ROWS_PER_S);
            if !due {
                continue;
            }
            self.last_printed_ns[g] = Some(t_ns);
            self.printed += 1;
            let values = block.values.get(k * width..(k + 1) * width).unwrap_or(&[]);
            self.write(&format_row(&group, t_ns, values))?;
        }
        Ok(())
    }

    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError> {
        let index = EventKind::ALL.iter().position(|k| *k == event.kind);
        if let Some(i) = index {
            self.events[i] += 1;
        }
        let group = event
            .group
            .and_then(|g| self.groups.get(usize::from(g)))
            .map_or(String::new(), |g| format!(" {}", g.name));
        self.write(&format!(
            "event {}{group}: {}",
            kind_name(event.kind),
            event.message
        ))
    }

    fn finish(mut self: Box<Self>) -> Result<String, RecordingError> {
        self.out.flush().map_err(stdout_error)?;
        Ok(self.summary())
    }
}

/// Run `sources` into the printing sink only; the closing counts and the
/// never-silent checks are `record`'s. Returns whether data was lost.
pub fn run(
    sources: Vec<Box<dyn Source>>,
    specs: &[rigscope::rig::SourceSpec],
    duration_s: Option<f64>,
) -> Result<bool> {
    let groups = all_groups(&sources);
    let sink = SinkSpec::lossless("dry run", DryRunSink::new(std::io::stdout(), &groups));
    let mut report = run_pipeline_with_status(sources, vec![sink], duration_s, false)?;
    let notes: Vec<rigscope::session::InputNote> = specs
        .iter()
        .filter_map(rigscope::session::InputNote::of_spec)
        .collect();
    conclude_inputs(&mut report, &notes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rigscope::recording::ChannelInfo;

    fn group() -> ChannelGroup {
        let channel = |name: &str, unit: &str| ChannelInfo::new(name, "voltage", unit);
        ChannelGroup {
            name: "daq".into(),
            channels: vec![channel("a_base", "m/s^2"), channel("v_load", "V")],
        }
    }

    #[test]
    fn rows_name_their_channels_and_units_and_are_thinned_not_lost() {
        let mut sink = DryRunSink::new(Vec::new(), &[group()]);
        let mut block = SampleBlock::new(0, 0, 0);
        // 1 s at 1 kHz: 1000 rows counted, 10 printed.
        for k in 0..1000 {
            block.t_source_ns.push(k * 1_000_000);
            block.values.extend([k as f64, -0.5]);
        }
        sink.write_block(&block).unwrap();
        sink.write_event(&Event {
            t_ns: 0,
            kind: EventKind::ParseError,
            group: Some(0),
            count: 1,
            message: "line 7: \"1,x\" (a field is not a number)".into(),
        })
        .unwrap();
        let text = String::from_utf8(sink.out.clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 11, "{text}");
        assert_eq!(lines[0], "daq  0.000 s  a_base=0 m/s^2  v_load=-0.5 V");
        assert_eq!(lines[1], "daq  0.100 s  a_base=100 m/s^2  v_load=-0.5 V");
        assert_eq!(
            lines[10],
            format!(
                "event {} daq: line 7: \"1,x\" (a field is not a number)",
                kind_name(EventKind::ParseError)
            )
        );
        assert_eq!(
            sink.summary(),
            format!(
                "wrote nothing (dry run): 1000 rows decoded, 10 printed; events: 1 {}",
                kind_name(EventKind::ParseError)
            )
        );
    }
}
