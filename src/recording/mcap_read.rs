//! The reader: turns the bytes of a rigscope MCAP file back into groups,
//! metadata, the rig TOML, sample blocks and events, bit for bit. Foreign
//! MCAP files (no `rigscope.recording` metadata, or channels with schemas
//! rigscope did not write) are refused with [`RecordingError::NotRigscope`].
//! It reads from a byte slice; opening files is the caller's business.

use std::collections::{BTreeMap, HashMap};

use mcap::records::Record;

use super::error::RecordingError;
use super::mcap_write::{
    EVENTS_TOPIC, FORMAT, META_CHANNELS, META_RECORDING, RIG_ATTACHMENT, RecordingMeta,
};
use super::proto;
use super::sample::{ChannelGroup, Event, SampleBlock};
use super::scan::{self, Visitor, Walk};

/// Everything a recording holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub groups: Vec<ChannelGroup>,
    pub meta: RecordingMeta,
    /// Blocks in file order.
    pub blocks: Vec<SampleBlock>,
    pub events: Vec<Event>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum ChannelKind {
    Block { group: u16 },
    Events,
}

struct ChannelEntry {
    topic: String,
    kind: ChannelKind,
}

/// A decoded rigscope message.
pub(crate) enum Decoded {
    Block(SampleBlock),
    Event(Event),
}

/// Collects metadata and decodes messages as the walk delivers them; what
/// happens to decoded messages is up to `on_message`.
pub(crate) struct Assembler<F> {
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, ChannelEntry>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub rig_toml: Option<String>,
    on_message: F,
}

impl<F: FnMut(Decoded) -> Result<(), RecordingError>> Assembler<F> {
    pub fn new(on_message: F) -> Self {
        Assembler {
            schemas: HashMap::new(),
            channels: HashMap::new(),
            metadata: BTreeMap::new(),
            rig_toml: None,
            on_message,
        }
    }

    fn channel(&self, c: &mcap::records::Channel) -> Result<ChannelEntry, RecordingError> {
        let foreign = |why: String| RecordingError::NotRigscope { reason: why };
        let (name, encoding) = self.schemas.get(&c.schema_id).ok_or_else(|| {
            foreign(format!(
                "channel {} has unknown schema id {}",
                c.topic, c.schema_id
            ))
        })?;
        if encoding != proto::SCHEMA_ENCODING || c.message_encoding != proto::MESSAGE_ENCODING {
            return Err(foreign(format!(
                "channel {} uses schema encoding {encoding:?} and message encoding {:?}",
                c.topic, c.message_encoding
            )));
        }
        let kind = match name.as_str() {
            proto::SAMPLE_BLOCK_SCHEMA => {
                let group = c
                    .metadata
                    .get("group_index")
                    .and_then(|g| g.parse().ok())
                    .ok_or_else(|| foreign(format!("channel {} has no group_index", c.topic)))?;
                ChannelKind::Block { group }
            }
            proto::EVENT_SCHEMA if c.topic == EVENTS_TOPIC => ChannelKind::Events,
            other => {
                return Err(foreign(format!(
                    "channel {} uses schema {other:?}",
                    c.topic
                )));
            }
        };
        Ok(ChannelEntry {
            topic: c.topic.clone(),
            kind,
        })
    }

    fn message(
        &mut self,
        header: &mcap::records::MessageHeader,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let entry =
            self.channels
                .get(&header.channel_id)
                .ok_or_else(|| RecordingError::NotRigscope {
                    reason: format!("message on unknown channel id {}", header.channel_id),
                })?;
        let bad = |reason: String| RecordingError::BadMessage {
            topic: entry.topic.clone(),
            sequence: header.sequence,
            reason,
        };
        let decoded = match entry.kind {
            ChannelKind::Block { group } => {
                let w = proto::decode_block(data).map_err(bad)?;
                let rows = w.t_ns.len();
                if rows.checked_mul(w.n_channels as usize) != Some(w.values.len()) {
                    return Err(bad(format!(
                        "{rows} rows of {} channels but {} values",
                        w.n_channels,
                        w.values.len()
                    )));
                }
                Decoded::Block(SampleBlock {
                    group,
                    first_seq: w.first_seq,
                    t_source_ns: w.t_ns,
                    t_host_ns: w.t_host_ns,
                    values: w.values,
                })
            }
            ChannelKind::Events => Decoded::Event(proto::decode_event(data).map_err(bad)?),
        };
        (self.on_message)(decoded)
    }
}

impl<F: FnMut(Decoded) -> Result<(), RecordingError>> Visitor for Assembler<F> {
    fn record(&mut self, _offset: u64, record: Record<'_>) -> Result<(), RecordingError> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let entry = self.channel(&c)?;
                self.channels.insert(c.id, entry);
            }
            Record::Message { header, data } => self.message(&header, &data)?,
            Record::Metadata(m) => {
                self.metadata.insert(m.name, m.metadata);
            }
            Record::Attachment { header, data, .. } if header.name == RIG_ATTACHMENT => {
                self.rig_toml = Some(String::from_utf8_lossy(&data).into_owned());
            }
            _ => {}
        }
        Ok(())
    }
}

fn bad_meta(name: &str, key: &str, reason: &str) -> RecordingError {
    RecordingError::BadMetadata {
        name: name.into(),
        key: key.into(),
        reason: reason.into(),
    }
}

/// The recording metadata, or `NotRigscope` if the file has none.
pub(crate) fn parse_meta(
    metadata: &BTreeMap<String, BTreeMap<String, String>>,
    rig_toml: Option<String>,
) -> Result<RecordingMeta, RecordingError> {
    let m = metadata
        .get(META_RECORDING)
        .filter(|m| m.get("format").map(String::as_str) == Some(FORMAT))
        .ok_or_else(|| RecordingError::NotRigscope {
            reason: format!("no {META_RECORDING:?} metadata record with format {FORMAT:?}"),
        })?;
    let get = |k: &str| {
        m.get(k)
            .cloned()
            .ok_or_else(|| bad_meta(META_RECORDING, k, "missing"))
    };
    let command_line: Vec<String> = serde_json::from_str(&get("command_line")?)
        .map_err(|e| bad_meta(META_RECORDING, "command_line", &e.to_string()))?;
    let start_time_ns = get("start_time_ns")?
        .parse()
        .map_err(|_| bad_meta(META_RECORDING, "start_time_ns", "not an integer"))?;
    let extra = m
        .iter()
        .filter_map(|(k, v)| Some((k.strip_prefix("extra.")?.to_string(), v.clone())))
        .collect();
    Ok(RecordingMeta {
        rig_toml: rig_toml.unwrap_or_default(),
        rig_name: get("rig_name")?,
        rigscope_version: get("rigscope_version")?,
        command_line,
        start_time_ns,
        extra,
    })
}

pub(crate) fn parse_groups(
    metadata: &BTreeMap<String, BTreeMap<String, String>>,
) -> Result<Vec<ChannelGroup>, RecordingError> {
    let json = metadata
        .get(META_CHANNELS)
        .and_then(|m| m.get("groups"))
        .ok_or_else(|| bad_meta(META_CHANNELS, "groups", "missing"))?;
    serde_json::from_str(json).map_err(|e| bad_meta(META_CHANNELS, "groups", &e.to_string()))
}

/// Checks that every block fits its group.
fn check_blocks(groups: &[ChannelGroup], blocks: &[SampleBlock]) -> Result<(), RecordingError> {
    for b in blocks {
        let g = groups
            .get(usize::from(b.group))
            .ok_or(RecordingError::UnknownGroup {
                group: b.group,
                groups: groups.len(),
            })?;
        if b.rows().checked_mul(g.channels.len()) != Some(b.values.len()) {
            return Err(RecordingError::BlockShape {
                group: b.group,
                rows: b.rows(),
                channels: g.channels.len(),
                values: b.values.len(),
            });
        }
    }
    Ok(())
}

/// Reads a complete rigscope recording. A truncated or damaged file is an
/// error naming the byte offset; `recover` rebuilds what can be kept.
pub fn read_recording(bytes: &[u8]) -> Result<Recording, RecordingError> {
    let mut blocks = Vec::new();
    let mut events = Vec::new();
    let mut asm = Assembler::new(|d| {
        match d {
            Decoded::Block(b) => blocks.push(b),
            Decoded::Event(e) => events.push(e),
        }
        Ok(())
    });
    let walk: Walk = scan::walk(bytes, &mut asm)?;
    if let Some(stop) = walk.stop {
        return Err(stop);
    }
    let meta = parse_meta(&asm.metadata, asm.rig_toml.take())?;
    let groups = parse_groups(&asm.metadata)?;
    drop(asm);
    check_blocks(&groups, &blocks)?;
    Ok(Recording {
        groups,
        meta,
        blocks,
        events,
    })
}
