//! A recording played back through the pipeline: at a multiple of real time
//! or as fast as possible, optionally a time slice of it. The recording is
//! streamed from its file (`recording::RecordingReader`) on a reader
//! thread a few chunks ahead of the pacing loop, so memory does not grow
//! with the recording; a slice starts at its chunk, found by the index.

use super::{Feed, PipelineError, Source, SourceReport, SourceRun};
use crate::recording::{ChannelGroup, Item, RecordingError, RecordingReader, SampleBlock, Window};
use std::io::{Read, Seek};

/// Replay options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Times real time; None: as fast as possible.
    pub speed: Option<f64>,
    /// Slice, seconds from the recording's first sample.
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
}

/// Batches of items handed from the reader thread to the pacing loop: at
/// most this many items...
const BATCH: usize = 256;
/// ...and at most about this many sample values (256 KiB). Counting items
/// alone let 8 batches of 256 blocks (20 MB of 13-channel, 100-row blocks)
/// wait in the queue once the consumer fell behind, so peak memory of a
/// max-speed replay was 1.8 times higher on an hour-long file than on a
/// 10-minute one (which ends before the queue fills).
const BATCH_VALUES: usize = 32 << 10;
/// Batches in flight: a few chunks' worth.
const BATCHES_AHEAD: usize = 4;

pub struct ReplaySource<R = std::fs::File> {
    pub name: String,
    pub reader: RecordingReader<R>,
    pub options: ReplayOptions,
}

impl<R: Read + Seek> ReplaySource<R> {
    /// First sample time in the recording (ns).
    pub fn first_ns(&mut self) -> Result<Option<i64>, RecordingError> {
        self.reader.first_sample_ns(None)
    }
}

/// Keep the rows of `b` with `lo <= t < hi`; None when none remain. A
/// block whose rows are all kept (every block but the slice's first and
/// last) is handed on as it is, not copied.
fn slice(b: SampleBlock, lo: i64, hi: i64) -> Option<SampleBlock> {
    let inside = |t: &i64| (lo..hi).contains(t);
    if b.t_source_ns.iter().all(inside) {
        return (b.rows() > 0).then_some(b);
    }
    let rows = b.rows();
    let channels = b.values.len().checked_div(rows).unwrap_or(0);
    let first = b.t_source_ns.iter().position(inside)?;
    let mut out = SampleBlock::new(b.group, b.first_seq + first as u64, b.t_host_ns);
    for (k, t) in b.t_source_ns.iter().enumerate().filter(|(_, t)| inside(t)) {
        out.push_row(*t, &b.values[k * channels..(k + 1) * channels]);
    }
    Some(out)
}

/// Streams `reader`'s items of `[lo, hi)` into `tx`, cut to the slice and
/// with groups moved by `group_base`; stops when the receiver is gone.
fn read_slice<R: Read + Seek>(
    reader: RecordingReader<R>,
    window: Window,
    (lo, hi): (i64, i64),
    group_base: u16,
    tx: tokio::sync::mpsc::Sender<Result<Vec<(i64, Item)>, RecordingError>>,
) {
    let mut batch = Vec::with_capacity(BATCH);
    let mut values = 0;
    for item in reader.read(window) {
        let kept = match item {
            Err(e) => {
                let _ = tx.blocking_send(Err(e));
                return;
            }
            Ok(Item::Block(b)) => slice(b, lo, hi).map(|mut s| {
                s.group += group_base;
                (s.t_source_ns[0], Item::Block(s))
            }),
            Ok(Item::Event(mut e)) => (lo..hi).contains(&e.t_ns).then(|| {
                e.group = e.group.map(|g| g + group_base);
                (e.t_ns, Item::Event(e))
            }),
        };
        if let Some((_, Item::Block(b))) = &kept {
            values += b.values.len();
        }
        batch.extend(kept);
        if (batch.len() >= BATCH || values >= BATCH_VALUES)
            && tx
                .blocking_send(Ok(std::mem::replace(&mut batch, Vec::with_capacity(BATCH))))
                .is_err()
        {
            return;
        }
        if batch.is_empty() {
            values = 0;
        }
    }
    if !batch.is_empty() {
        let _ = tx.blocking_send(Ok(batch));
    }
}

impl<R: Read + Seek + Send + 'static> Source for ReplaySource<R> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        self.reader.groups().to_vec()
    }

    fn run(mut self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let name = self.name.clone();
            let t0 = self
                .first_ns()
                .map_err(|e| PipelineError::source(&name, e))?
                .unwrap_or(0);
            let from_ns = self.options.from_s.map(|s| t0 + (s * 1e9) as i64);
            let to_ns = self.options.to_s.map(|s| t0 + (s * 1e9) as i64);
            let (lo, hi) = (from_ns.unwrap_or(i64::MIN), to_ns.unwrap_or(i64::MAX));
            if let Some(speed) = self.options.speed {
                feed.pace(speed).origin(lo.max(t0));
            }
            let reader = self.reader;
            let (tx, mut rx) = tokio::sync::mpsc::channel(BATCHES_AHEAD);
            let window = Window { from_ns, to_ns };
            let group_base = feed.group_base;
            let thread = std::thread::Builder::new()
                .name(format!("replay {name}"))
                .spawn(move || read_slice(reader, window, (lo, hi), group_base, tx))
                .map_err(|e| {
                    PipelineError::source(&name, format!("cannot start the reader thread: {e}"))
                })?;
            let mut error = None;
            'play: while let Some(batch) = rx.recv().await {
                let batch = match batch {
                    Ok(b) => b,
                    Err(e) => {
                        error = Some(e);
                        break;
                    }
                };
                for (t, item) in batch {
                    if feed.is_stopped() || !feed.due(t).await {
                        break 'play;
                    }
                    let sent = match item {
                        Item::Block(b) => feed.block(b, None).await,
                        Item::Event(e) => feed.event(e).await,
                    };
                    if !sent {
                        break 'play;
                    }
                }
            }
            drop(rx);
            let _ = thread.join();
            match error {
                Some(e) => Err(PipelineError::source(&name, e)),
                None => Ok(SourceReport::named(name)),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::testutil;

    /// The reader thread's batches hold at most about `BATCH_VALUES`
    /// values (one block more at most), whatever the block size, and
    /// every block arrives. With 300-value blocks a batch of 256 blocks
    /// held 76,800 values.
    #[test]
    fn batches_are_bounded_by_values_as_well_as_items() {
        let blocks = testutil::sim_blocks(60.0, 100, 0);
        let bytes = testutil::write(&blocks, &[], Default::default());
        let reader = RecordingReader::open(std::io::Cursor::new(bytes)).unwrap();
        let (tx, mut rx) = tokio::sync::mpsc::channel(BATCHES_AHEAD);
        let thread = std::thread::spawn(move || {
            read_slice(reader, Window::default(), (i64::MIN, i64::MAX), 0, tx)
        });
        let (mut got, mut batches) = (0, 0);
        while let Some(batch) = rx.blocking_recv() {
            let batch = batch.unwrap();
            let values: usize = batch
                .iter()
                .map(|(_, i)| match i {
                    Item::Block(b) => b.values.len(),
                    Item::Event(_) => 0,
                })
                .sum();
            assert!(values < BATCH_VALUES + 300, "{values} values in a batch");
            got += batch.len();
            batches += 1;
        }
        thread.join().unwrap();
        assert_eq!(got, blocks.len());
        assert!(batches > 5, "{batches} batches");
    }
}
