//! What the runner hands each source: its first group number, its bounded
//! output, the stop signal, and the one paced send every source uses. A
//! source says only what is its own (how it reads and decodes); waiting
//! for source time, watching the stop while it waits, and sending through
//! the overflow policy are done here, once. This module must not read
//! devices or files.

use super::pace::Pace;
use super::{PipelineError, SourceReport};
use crate::acquire::{SourceOutput, Stop};
use crate::recording::{Event, SampleBlock};

/// A source's side of the runner.
pub struct Feed {
    /// The source's first channel group: its groups are numbered from here.
    pub group_base: u16,
    pub out: SourceOutput,
    pub stop: Stop,
    pace: Option<Pace>,
}

impl Feed {
    pub fn new(group_base: u16, out: SourceOutput, stop: Stop) -> Feed {
        Feed {
            group_base,
            out,
            stop,
            pace: None,
        }
    }

    /// Pace what follows by source time, `speed` times real time (a feed
    /// that is never paced sends as fast as the pipeline takes it). The
    /// pace starts at its origin if one is set, else at the first block
    /// sent.
    pub fn pace(&mut self, speed: f64) -> &mut Pace {
        self.pace.insert(Pace::new(speed))
    }

    pub fn is_stopped(&self) -> bool {
        self.stop.is_stopped()
    }

    /// Wait until source time `t_ns` is due (a paced feed; an unpaced one
    /// does not wait); false when the stop fired first, or had fired.
    pub async fn due(&mut self, t_ns: i64) -> bool {
        match &mut self.pace {
            Some(pace) => pace.until(t_ns, &mut self.stop).await,
            None => true,
        }
    }

    /// Send `block` once source time `due_ns` is due (see [`Feed::due`];
    /// `None`: at once). False when this source should end: stopped while
    /// it waited, or the pipeline has closed.
    pub async fn block(&mut self, block: SampleBlock, due_ns: Option<i64>) -> bool {
        if let (Some(pace), Some(&first)) = (&mut self.pace, block.t_source_ns.first()) {
            pace.origin(first);
        }
        if let Some(t) = due_ns
            && !self.due(t).await
        {
            return false;
        }
        self.out.block(block).await.is_ok()
    }

    /// Send an event (never dropped); false when the pipeline has closed.
    pub async fn event(&mut self, event: Event) -> bool {
        self.out.event(event).await.is_ok()
    }
}

impl SourceReport {
    /// The report of source `name` with nothing counted yet: the runner
    /// fills in rows, blocks and drops from the source's output.
    pub fn named(name: impl Into<String>) -> SourceReport {
        SourceReport {
            name: name.into(),
            ..Default::default()
        }
    }
}

impl PipelineError {
    /// Source `name` failed with `error`.
    pub fn source(name: &str, error: impl std::fmt::Display) -> PipelineError {
        PipelineError::Source {
            name: name.to_string(),
            message: error.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::{Overflow, SourceMessage};
    use std::time::Duration;

    fn block(t_ns: i64) -> SampleBlock {
        let mut b = SampleBlock::new(0, 0, 0);
        b.push_row(t_ns, &[1.0]);
        b
    }

    /// A paced feed starts at the first block's first sample when no
    /// origin is set: a block due 10 s after it waits, so a stop ends the
    /// wait and the block is not sent.
    #[tokio::test]
    async fn a_paced_block_waits_from_the_first_sample_and_stops() {
        let (tx, mut rx) = tokio::sync::mpsc::channel(8);
        let (stop_tx, stop) = Stop::new();
        let mut feed = Feed::new(0, SourceOutput::new(tx, Overflow::Wait), stop);
        feed.pace(1.0);
        let t0 = 1_000_000_000_000;
        assert!(feed.block(block(t0), Some(t0)).await, "due at once");
        assert!(matches!(rx.recv().await, Some(SourceMessage::Block(_))));
        let late = tokio::spawn(async move {
            let sent = feed.block(block(t0), Some(t0 + 10_000_000_000)).await;
            (sent, feed)
        });
        tokio::time::sleep(Duration::from_millis(20)).await;
        stop_tx.send(true).unwrap();
        // A guard against a hang, not a speed check.
        let (sent, _feed) = tokio::time::timeout(Duration::from_secs(60), late)
            .await
            .expect("the stop did not end the wait")
            .unwrap();
        assert!(!sent);
        assert!(rx.try_recv().is_err(), "nothing sent after the stop");
    }
}
