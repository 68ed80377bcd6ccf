//! The samples-out boundary: a [`SampleSink`] takes blocks and events. The
//! MCAP writer is one; [`MemorySink`] keeps them in memory for tests, up to
//! a fixed number of rows so it cannot grow without bound.

use super::error::RecordingError;
use super::sample::{Event, SampleBlock};

/// Where sample blocks and events go.
pub trait SampleSink {
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError>;
    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError>;
}

/// An in-memory sink holding at most `limit_rows` sample rows.
#[derive(Debug, Default)]
pub struct MemorySink {
    pub blocks: Vec<SampleBlock>,
    pub events: Vec<Event>,
    limit_rows: u64,
    rows: u64,
}

impl MemorySink {
    pub fn new(limit_rows: u64) -> Self {
        MemorySink {
            limit_rows,
            ..Default::default()
        }
    }

    pub fn rows(&self) -> u64 {
        self.rows
    }
}

impl SampleSink for MemorySink {
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        let rows = self.rows.saturating_add(block.rows() as u64);
        if rows > self.limit_rows {
            return Err(RecordingError::SinkFull {
                limit_rows: self.limit_rows,
            });
        }
        self.rows = rows;
        self.blocks.push(block.clone());
        Ok(())
    }

    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError> {
        // Events are rare (drops, reconnects); bound them like rows.
        if self.events.len() as u64 >= self.limit_rows {
            return Err(RecordingError::SinkFull {
                limit_rows: self.limit_rows,
            });
        }
        self.events.push(event.clone());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_sink_refuses_past_its_limit() {
        let mut sink = MemorySink::new(3);
        let mut b = SampleBlock::new(0, 0, 0);
        b.push_row(0, &[1.0]);
        b.push_row(1, &[2.0]);
        sink.write_block(&b).unwrap();
        assert!(matches!(
            sink.write_block(&b),
            Err(RecordingError::SinkFull { limit_rows: 3 })
        ));
        assert_eq!(sink.rows(), 2);
        assert_eq!(sink.blocks.len(), 1);
    }
}
