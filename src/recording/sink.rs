//! The samples-out boundary: one [`Sink`] trait that every consumer of
//! sample blocks and events implements (the MCAP writer and file, the live
//! view, the live fit, the model overlay, the dry run, the commands' own
//! taps), each with its own error type; [`SinkError`] erases that type for
//! the runner's list of sinks without flattening it (it stays the source,
//! and can be downcast). [`MemorySink`] keeps what it is given in memory,
//! up to a fixed number of rows, for tests and for commands that decode a
//! small file; like rerun's `MemorySink`, its [`MemoryStorage`] handle reads
//! it after the sink has moved to its thread. This module owns the trait
//! and the in-memory sink; it must not know file formats, threads or the
//! pipeline's routing.

use super::error::RecordingError;
use super::sample::{Event, SampleBlock};
use std::sync::{Arc, Mutex};

/// Where sample blocks and events go.
///
/// `write_event` has no default on purpose: events are the drops, gaps,
/// reconnects and parse errors of a run, and a default that ignored them
/// would lose them silently. A sink that has no use for them (a live fit)
/// says so in its own impl. `finish` defaults to an empty summary, which a
/// command prints as nothing (a sink that only feeds the command's own
/// summary); a sink that holds a file or a connection overrides it to
/// close it and say what it did.
pub trait Sink {
    /// What goes wrong in this sink, kept whole.
    type Error: std::error::Error + Send + Sync + 'static;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), Self::Error>;

    fn write_event(&mut self, event: &Event) -> Result<(), Self::Error>;

    /// Finish (close files, flush views); returns a one-line summary, or
    /// an empty one when the sink has nothing to say.
    fn finish(self: Box<Self>) -> Result<String, Self::Error> {
        Ok(String::new())
    }

    /// The file that holds what this sink has written if the process
    /// dies before `finish` (a recording's partial file); none by default,
    /// for sinks that keep no file.
    fn partial_file(&self) -> Option<&std::path::Path> {
        None
    }
}

/// A sink's error with its type erased, for a list of sinks of different
/// kinds: it displays as the error it holds, whose sources it keeps, and
/// [`downcast_ref`](Self::downcast_ref) gets that error back.
#[derive(Debug, thiserror::Error)]
#[error(transparent)]
pub struct SinkError(Box<dyn std::error::Error + Send + Sync + 'static>);

impl SinkError {
    /// `error` erased; an error that already is a `SinkError` is not
    /// wrapped twice.
    pub fn new<E: std::error::Error + Send + Sync + 'static>(error: E) -> SinkError {
        let boxed: Box<dyn std::error::Error + Send + Sync> = Box::new(error);
        match boxed.downcast::<SinkError>() {
            Ok(own) => *own,
            Err(other) => SinkError(other),
        }
    }

    /// The sink's own error, when it is an `E`.
    pub fn downcast_ref<E: std::error::Error + 'static>(&self) -> Option<&E> {
        self.0.downcast_ref::<E>()
    }

    /// `f` applied to the sink's own error when it is an `E`; any other
    /// error is kept as it is.
    pub fn map<E, F>(self, f: F) -> SinkError
    where
        E: std::error::Error + Send + Sync + 'static,
        F: FnOnce(E) -> E,
    {
        match self.0.downcast::<E>() {
            Ok(own) => SinkError::new(f(*own)),
            Err(other) => SinkError(other),
        }
    }
}

/// Any [`Sink`] as the runner holds it, in a list of sinks of different
/// kinds: the same three calls, with the error erased into [`SinkError`].
/// Every `Sink` is one (a blanket impl); nothing implements it by hand, so
/// there is still one sink trait to write.
pub trait AnySink {
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), SinkError>;
    fn write_event(&mut self, event: &Event) -> Result<(), SinkError>;
    fn finish(self: Box<Self>) -> Result<String, SinkError>;
    fn partial_file(&self) -> Option<&std::path::Path>;
}

impl<S: Sink> AnySink for S {
    fn write_block(&mut self, block: &SampleBlock) -> Result<(), SinkError> {
        Sink::write_block(self, block).map_err(SinkError::new)
    }

    fn write_event(&mut self, event: &Event) -> Result<(), SinkError> {
        Sink::write_event(self, event).map_err(SinkError::new)
    }

    fn finish(self: Box<Self>) -> Result<String, SinkError> {
        Sink::finish(self).map_err(SinkError::new)
    }

    fn partial_file(&self) -> Option<&std::path::Path> {
        Sink::partial_file(self)
    }
}

/// What a [`MemorySink`] was given.
#[derive(Debug, Default)]
pub struct Held {
    pub blocks: Vec<SampleBlock>,
    pub events: Vec<Event>,
    rows: u64,
}

impl Held {
    /// Sample rows held.
    pub fn rows(&self) -> u64 {
        self.rows
    }
}

/// A handle on what a [`MemorySink`] holds, readable from any thread while
/// and after the sink runs.
#[derive(Clone, Debug, Default)]
pub struct MemoryStorage(Arc<Mutex<Held>>);

impl MemoryStorage {
    /// Sample rows held so far.
    pub fn rows(&self) -> u64 {
        self.lock().rows
    }

    /// Everything held so far, leaving the storage empty (its row count
    /// too, so a sink still running can fill it again up to its limit).
    pub fn take(&self) -> Held {
        std::mem::take(&mut *self.lock())
    }

    /// Look at what is held without taking it.
    pub fn with<T>(&self, f: impl FnOnce(&Held) -> T) -> T {
        f(&self.lock())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Held> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// An in-memory sink holding at most `limit_rows` sample rows (and as many
/// events): past that it refuses with [`RecordingError::SinkFull`] rather
/// than grow without bound.
#[derive(Debug)]
pub struct MemorySink {
    storage: MemoryStorage,
    limit_rows: u64,
    summary: String,
}

impl MemorySink {
    pub fn new(limit_rows: u64) -> Self {
        MemorySink {
            storage: MemoryStorage::default(),
            limit_rows,
            summary: String::new(),
        }
    }

    /// The summary `finish` returns (default: none).
    pub fn with_summary(mut self, summary: impl Into<String>) -> Self {
        self.summary = summary.into();
        self
    }

    /// The handle to read it with.
    pub fn storage(&self) -> MemoryStorage {
        self.storage.clone()
    }

    pub fn rows(&self) -> u64 {
        self.storage.rows()
    }

    fn full(&self) -> RecordingError {
        RecordingError::SinkFull {
            limit_rows: self.limit_rows,
        }
    }
}

impl Sink for MemorySink {
    type Error = RecordingError;

    fn write_block(&mut self, block: &SampleBlock) -> Result<(), RecordingError> {
        let mut held = self.storage.lock();
        let rows = held.rows.saturating_add(block.rows() as u64);
        if rows > self.limit_rows {
            return Err(self.full());
        }
        held.rows = rows;
        held.blocks.push(block.clone());
        Ok(())
    }

    fn write_event(&mut self, event: &Event) -> Result<(), RecordingError> {
        let mut held = self.storage.lock();
        // Events are rare (drops, reconnects); bound them like rows.
        if held.events.len() as u64 >= self.limit_rows {
            return Err(self.full());
        }
        held.events.push(event.clone());
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<String, RecordingError> {
        Ok(self.summary)
    }
}

#[cfg(test)]
mod tests {
    use super::{Event, MemorySink, RecordingError, SampleBlock, Sink, SinkError};

    fn block() -> SampleBlock {
        let mut b = SampleBlock::new(0, 0, 0);
        b.push_row(0, &[1.0]);
        b.push_row(1, &[2.0]);
        b
    }

    #[test]
    fn memory_sink_refuses_past_its_limit() {
        let mut sink = MemorySink::new(3);
        let storage = sink.storage();
        sink.write_block(&block()).unwrap();
        assert!(matches!(
            sink.write_block(&block()),
            Err(RecordingError::SinkFull { limit_rows: 3 })
        ));
        assert_eq!(sink.rows(), 2);
        assert_eq!(storage.with(|h| h.blocks.len()), 1);
    }

    #[test]
    fn memory_sink_events_are_bounded_too() {
        let mut sink = MemorySink::new(1);
        let e = Event {
            t_ns: 0,
            kind: super::super::EventKind::Drop,
            group: None,
            count: 1,
            message: "x".into(),
        };
        sink.write_event(&e).unwrap();
        assert!(sink.write_event(&e).is_err());
        assert_eq!(sink.storage().take().events.len(), 1);
    }

    #[test]
    fn an_erased_error_keeps_its_type_and_is_not_wrapped_twice() {
        use super::AnySink;
        let mut sink: Box<dyn AnySink> = Box::new(MemorySink::new(1));
        let e = sink.write_block(&block()).unwrap_err();
        assert!(matches!(
            e.downcast_ref::<RecordingError>(),
            Some(RecordingError::SinkFull { limit_rows: 1 })
        ));
        let again = SinkError::new(e);
        assert!(again.downcast_ref::<RecordingError>().is_some());
        let mapped = again.map(|_: RecordingError| RecordingError::SinkFull { limit_rows: 9 });
        assert_eq!(
            mapped.to_string(),
            RecordingError::SinkFull { limit_rows: 9 }.to_string()
        );
    }
}
