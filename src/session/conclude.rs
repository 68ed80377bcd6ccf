//! The end of a run as a command reports it: a line per source (rows,
//! blocks, drops, its details), per source error, per source that read
//! bad input, per live view that fell behind and per sink that had
//! something to say; then whether the run failed (a sink did not finish,
//! or, never silent, nothing usable was decoded) and whether data was
//! lost. It owns that policy and its wording; the command prints the
//! lines and turns the failure into its exit code.

use super::inputs::{self, InputNote};
use crate::pipeline::PipelineReport;

/// What a finished run says.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Conclusion {
    /// For stderr, in order, whatever the outcome.
    pub lines: Vec<String>,
    /// Why the run failed: the sinks that did not finish, else the inputs
    /// that decoded nothing usable (see [`inputs::check`]).
    pub failure: Option<String>,
    /// Rows were dropped or a source failed (exit code 3 when nothing
    /// failed).
    pub lost: bool,
}

/// The conclusion of `report`, with what the command knows of its file
/// sources (`notes`: which file, how its format was chosen) laid on it.
pub fn conclude_inputs(report: &mut PipelineReport, notes: &[InputNote]) -> Conclusion {
    inputs::annotate(report, notes);
    conclude(report, notes)
}

/// The conclusion of `report`, the messages naming the files of `notes`.
pub fn conclude(report: &PipelineReport, notes: &[InputNote]) -> Conclusion {
    let mut lines = Vec::new();
    for s in &report.sources {
        let dropped = if s.dropped_rows > 0 {
            format!(", DROPPED {} rows", s.dropped_rows)
        } else {
            String::new()
        };
        lines.push(format!(
            "source {}: {} rows in {} blocks{dropped}{}",
            s.name, s.rows, s.blocks, s.detail
        ));
    }
    for e in &report.source_errors {
        lines.push(format!("source error: {}", inputs::name_file(e, notes)));
    }
    lines.extend(report.sources.iter().filter_map(inputs::rejected_summary));
    for (name, n) in &report.lossy_drops {
        if *n > 0 {
            lines.push(format!(
                "{name}: fell behind, {n} rows not shown (recorded as events)"
            ));
        }
    }
    let mut failed = Vec::new();
    for (name, r) in &report.sinks {
        match r {
            // Each sink says what it did ("wrote recording X: ...",
            // "played X: ...", "live view ..."); one that only feeds the
            // command (a tap for its own summary) says nothing.
            Ok(summary) if summary.is_empty() => {}
            Ok(summary) => lines.push(summary.clone()),
            Err(e) => failed.push(format!("{name}: {e}")),
        }
    }
    let failure = if failed.is_empty() {
        inputs::check(report, notes).err()
    } else {
        Some(failed.join("; "))
    };
    Conclusion {
        lines,
        failure,
        lost: report.lost_rows() > 0 || !report.source_errors.is_empty(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{SinkFailure, SourceReport};

    #[test]
    fn a_failed_sink_fails_the_run_and_the_lines_still_say_what_came() {
        let mut report = PipelineReport::default();
        report.sources.push(SourceReport {
            name: "sim".into(),
            rows: 10,
            blocks: 1,
            dropped_rows: 2,
            ..SourceReport::default()
        });
        report
            .sinks
            .push(("a.mcap".into(), Ok("wrote a.mcap".into())));
        report.sinks.push(("b".into(), Err(SinkFailure::Panicked)));
        let c = conclude(&report, &[]);
        assert_eq!(
            c.lines,
            [
                "source sim: 10 rows in 1 blocks, DROPPED 2 rows",
                "wrote a.mcap"
            ]
        );
        assert_eq!(c.failure.as_deref(), Some("b: sink thread panicked"));
        assert!(c.lost);
    }

    #[test]
    fn a_run_that_decoded_nothing_fails() {
        let mut report = PipelineReport::default();
        report.sources.push(SourceReport::named("sim"));
        let c = conclude_inputs(&mut report, &[]);
        assert!(c.failure.is_some_and(|f| f.contains("no samples decoded")));
        assert!(!c.lost);
    }
}
