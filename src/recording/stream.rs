//! The streaming reader: a rigscope recording on any `Read + Seek`, read
//! a chunk at a time, so memory is bounded by a few chunks and not by the
//! file. [`RecordingReader::open`] reads the footer and the summary section
//! (chunk indexes, schemas, channels, metadata and attachment indexes) and
//! then the metadata records and the rig attachment by offset; a complete
//! file without a summary gets a framing-only pass instead (`index`). A
//! file that does not end in a footer is refused with the error a full
//! read gives (`recover` rebuilds it). [`RecordingReader::read`] then
//! yields sample blocks and events in log-time order (block first-sample
//! time, event time; blocks before events at equal times, file order
//! after that), reading only the chunks that can hold the requested time
//! window.
//!
//! Ordering: items are merged across chunks with a look-ahead bound, the
//! earliest message start of the chunks still to be read (from the chunk
//! index), so the order equals a sort of the whole file whenever chunks
//! overlap only a little in time; rigscope's writer writes chunks in time
//! order. A foreign writer's file whose chunks overlap a lot is still read
//! in order, with more items held back. Memory then grows with the
//! overlap, not with the file.

use std::cmp::{Ordering, Reverse};
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::io::{Read, Seek};

use mcap::records::{Record, op};

use super::error::RecordingError;
use super::index::{self, ChunkRef, Index};
use super::input::Input;
use super::mcap_read::{
    ChannelEntry, ChannelKind, Decoded, Recording, channel_entry, check_blocks, decode_message,
    parse_groups, parse_meta,
};
use super::mcap_write::RIG_ATTACHMENT;
use super::sample::{ChannelGroup, Event, SampleBlock};
use super::scan::{self, Mode};

/// A block or an event, as [`RecordingReader::read`] yields them.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Block(SampleBlock),
    Event(Event),
}

impl Item {
    /// The log-time order key: a block's first sample time, an event's time.
    pub fn time_ns(&self) -> i64 {
        match self {
            Item::Block(b) => b.t_source_ns.first().copied().unwrap_or(b.t_host_ns),
            Item::Event(e) => e.t_ns,
        }
    }
}

/// Source-time bounds, ns: items that can hold times in `[from, to)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Window {
    pub from_ns: Option<i64>,
    pub to_ns: Option<i64>,
}

/// MCAP log times are unsigned; rigscope clamps negative times to 0.
fn log_time(t: i64) -> u64 {
    u64::try_from(t).unwrap_or(0)
}

/// An open recording.
pub struct RecordingReader<R> {
    input: Input<R>,
    index: Index,
    groups: Vec<ChannelGroup>,
    meta: super::mcap_write::RecordingMeta,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, ChannelEntry>,
}

impl<R: Read + Seek> RecordingReader<R> {
    /// Opens a complete recording: reads its summary and metadata only.
    pub fn open(r: R) -> Result<Self, RecordingError> {
        let mut input = Input::new(r)?;
        let magic = input.read_at(0, mcap::MAGIC.len())?;
        scan::check_magic(&magic, 0)?;
        let index = match index::from_summary(&mut input)? {
            Some(index) => index,
            None if index::footer(&mut input)?.is_some() => index::by_framing(&mut input)?,
            None => return Err(why_unreadable(input)),
        };
        let mut metadata = BTreeMap::new();
        for (_, offset) in &index.metadata {
            let (name, m) = index::metadata_at(&mut input, *offset)?;
            metadata.insert(name, m);
        }
        let rig_toml = match index.attachments.iter().find(|(n, _)| n == RIG_ATTACHMENT) {
            Some((_, offset)) => Some(
                String::from_utf8_lossy(&index::attachment_at(&mut input, *offset)?).into_owned(),
            ),
            None => None,
        };
        let schemas = index.schemas.clone();
        let mut channels = HashMap::new();
        for c in &index.channels {
            channels.insert(c.id, channel_entry(&schemas, c)?);
        }
        let meta = parse_meta(&metadata, rig_toml)?;
        let groups = parse_groups(&metadata)?;
        Ok(RecordingReader {
            input,
            index,
            groups,
            meta,
            metadata,
            schemas,
            channels,
        })
    }

    pub fn groups(&self) -> &[ChannelGroup] {
        &self.groups
    }

    pub fn meta(&self) -> &super::mcap_write::RecordingMeta {
        &self.meta
    }

    /// Every metadata record, by name.
    pub fn metadata(&self) -> &BTreeMap<String, BTreeMap<String, String>> {
        &self.metadata
    }

    pub fn index(&self) -> &Index {
        &self.index
    }

    /// The file size in bytes.
    pub fn file_len(&self) -> u64 {
        self.input.len()
    }

    /// The channel ids of the groups' sample blocks.
    fn block_channels(&self) -> Vec<(u16, u16)> {
        self.channels
            .iter()
            .filter_map(|(&id, e)| match e.kind {
                ChannelKind::Block { group } => Some((id, group)),
                ChannelKind::Events => None,
            })
            .collect()
    }

    /// Decodes the chunk at `offset` into items (file order).
    fn chunk_items(&mut self, offset: u64) -> Result<Vec<Item>, RecordingError> {
        let (opcode, body, _) = self.input.frame(offset)?;
        if opcode != op::CHUNK {
            return Err(RecordingError::BadRecord {
                offset,
                opcode,
                reason: "the chunk index points at a record that is not a chunk".into(),
            });
        }
        let inner = scan::chunk_data(offset, &body)?;
        drop(body);
        let mut items = Vec::new();
        for record in scan::chunk_records(offset, &inner)? {
            match record {
                Record::Schema { header, .. } => {
                    self.schemas
                        .insert(header.id, (header.name, header.encoding));
                }
                Record::Channel(c) => {
                    let entry = channel_entry(&self.schemas, &c)?;
                    self.channels.insert(c.id, entry);
                }
                Record::Message { header, data } => {
                    items.push(match decode_message(&self.channels, &header, &data)? {
                        Decoded::Block(b) => {
                            check_blocks(&self.groups, std::slice::from_ref(&b))?;
                            Item::Block(b)
                        }
                        Decoded::Event(e) => Item::Event(e),
                    });
                }
                _ => {}
            }
        }
        Ok(items)
    }

    /// The first sample time of `group` (any group with `None`): decodes
    /// only the first chunk that holds each group's channel.
    pub fn first_sample_ns(&mut self, group: Option<u16>) -> Result<Option<i64>, RecordingError> {
        let wanted: Vec<(u16, u16)> = self
            .block_channels()
            .into_iter()
            .filter(|(_, g)| group.is_none_or(|w| w == *g))
            .collect();
        let mut first: Option<i64> = None;
        let mut seen = vec![false; wanted.len()];
        for k in 0..self.index.chunks.len() {
            let chunk = self.index.chunks[k];
            let news = (0..wanted.len()).any(|i| !seen[i] && chunk.may_hold(wanted[i].0));
            if !news {
                continue;
            }
            for item in self.chunk_items(chunk.offset)? {
                if let Item::Block(b) = item
                    && let Some(i) = wanted.iter().position(|(_, g)| *g == b.group)
                    && !seen[i]
                    && let Some(&t) = b.t_source_ns.first()
                {
                    seen[i] = true;
                    first = Some(first.map_or(t, |f| f.min(t)));
                }
            }
            if seen.iter().all(|&s| s) {
                break;
            }
        }
        Ok(first)
    }

    /// The chunks (positions in the index) that can hold items of `w`:
    /// those with a message at or after `from` and before `to`, and, for
    /// each group, the last chunk before them that holds the group (its
    /// last block may run past `from`; a group's blocks follow each other
    /// in time, so no earlier one can).
    fn chunks_for(&self, w: Window) -> Vec<u32> {
        let chunks = &self.index.chunks;
        let before_to = |c: &ChunkRef| w.to_ns.is_none_or(|to| to <= 0 || c.start < log_time(to));
        let from = w.from_ns.map(log_time).unwrap_or(0);
        let mut keep: Vec<bool> = chunks
            .iter()
            .map(|c| c.end >= from && before_to(c))
            .collect();
        if from > 0 {
            for (id, _) in self.block_channels() {
                let last_before = chunks.iter().rposition(|c| c.end < from && c.may_hold(id));
                if let Some(i) = last_before {
                    keep[i] = before_to(&chunks[i]);
                }
            }
        }
        (0..chunks.len() as u32)
            .filter(|&i| keep[i as usize])
            .collect()
    }

    /// Blocks and events that can hold times in `w`, in log-time order.
    /// Blocks come whole: cutting them to the window is the caller's.
    pub fn read(self, w: Window) -> Items<R> {
        let order = self.chunks_for(w);
        // The earliest start among the chunks from position i on.
        let mut bound = vec![u64::MAX; order.len() + 1];
        for i in (0..order.len()).rev() {
            bound[i] = bound[i + 1].min(self.index.chunks[order[i] as usize].start);
        }
        Items {
            reader: self,
            order,
            bound,
            next: 0,
            held: BinaryHeap::new(),
            seq: 0,
            failed: false,
        }
    }

    /// The whole recording in memory, as [`super::read_recording`] gives it
    /// (blocks in log-time order; for rigscope's files that is file order).
    pub fn read_all(self) -> Result<Recording, RecordingError> {
        let groups = self.groups.clone();
        let meta = self.meta.clone();
        let (mut blocks, mut events) = (Vec::new(), Vec::new());
        for item in self.read(Window::default()) {
            match item? {
                Item::Block(b) => blocks.push(b),
                Item::Event(e) => events.push(e),
            }
        }
        Ok(Recording {
            groups,
            meta,
            blocks,
            events,
        })
    }
}

/// Why a file without a footer cannot be read: the strict walk's stop.
fn why_unreadable<R: Read + Seek>(input: Input<R>) -> RecordingError {
    struct Nothing;
    impl scan::Visitor for Nothing {
        fn record(&mut self, _: u64, _: Record<'_>) -> Result<(), RecordingError> {
            Ok(())
        }
    }
    let len = input.len();
    match scan::walk(input.into_inner(), Mode::Strict, &mut Nothing) {
        Ok(w) => w.stop.unwrap_or(RecordingError::Truncated {
            offset: len,
            needed: 8,
            available: 0,
        }),
        Err(e) => e,
    }
}

/// An item with its place in the merge.
struct Held {
    time: i64,
    is_event: bool,
    seq: u64,
    item: Item,
}

impl Held {
    fn key(&self) -> (i64, bool, u64) {
        (self.time, self.is_event, self.seq)
    }
}

impl PartialEq for Held {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Held {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key().cmp(&other.key())
    }
}

/// The items of [`RecordingReader::read`].
pub struct Items<R> {
    reader: RecordingReader<R>,
    /// Index positions of the chunks to read, in file order.
    order: Vec<u32>,
    bound: Vec<u64>,
    next: usize,
    held: BinaryHeap<Reverse<Held>>,
    seq: u64,
    failed: bool,
}

impl<R> Items<R> {
    /// Chunks read so far.
    pub fn chunks_read(&self) -> usize {
        self.next
    }
}

impl<R: Read + Seek> Items<R> {
    /// Whether the earliest held item may go: nothing still to read can
    /// come before it.
    fn ready(&self) -> bool {
        match self.held.peek() {
            Some(Reverse(h)) => log_time(h.time) < self.bound[self.next],
            None => false,
        }
    }

    fn load_next(&mut self) -> Result<(), RecordingError> {
        let offset = self.reader.index.chunks[self.order[self.next] as usize].offset;
        self.next += 1;
        for item in self.reader.chunk_items(offset)? {
            let is_event = matches!(item, Item::Event(_));
            self.held.push(Reverse(Held {
                time: item.time_ns(),
                is_event,
                seq: self.seq,
                item,
            }));
            self.seq += 1;
        }
        Ok(())
    }
}

impl<R: Read + Seek> Iterator for Items<R> {
    type Item = Result<Item, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        while !self.ready() && self.next < self.order.len() {
            if let Err(e) = self.load_next() {
                self.failed = true;
                return Some(Err(e));
            }
        }
        self.held.pop().map(|Reverse(h)| Ok(h.item))
    }
}

#[cfg(test)]
#[path = "stream_tests.rs"]
mod tests;
