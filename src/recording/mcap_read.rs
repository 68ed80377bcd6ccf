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
pub(crate) enum ChannelKind {
    Block { group: u16 },
    Events,
}

pub(crate) struct ChannelEntry {
    pub topic: String,
    pub kind: ChannelKind,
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

    fn message(
        &mut self,
        header: &mcap::records::MessageHeader,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let decoded = decode_message(&self.channels, header, data)?;
        (self.on_message)(decoded)
    }
}

/// What a channel carries, checked against its schema: `NotRigscope` for
/// a channel rigscope did not write.
pub(crate) fn channel_entry(
    schemas: &HashMap<u16, (String, String)>,
    c: &mcap::records::Channel,
) -> Result<ChannelEntry, RecordingError> {
    let foreign = |why: String| RecordingError::NotRigscope { reason: why };
    let (name, encoding) = schemas.get(&c.schema_id).ok_or_else(|| {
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

/// Decodes one message on a known channel.
pub(crate) fn decode_message(
    channels: &HashMap<u16, ChannelEntry>,
    header: &mcap::records::MessageHeader,
    data: &[u8],
) -> Result<Decoded, RecordingError> {
    let entry = channels
        .get(&header.channel_id)
        .ok_or_else(|| RecordingError::NotRigscope {
            reason: format!("message on unknown channel id {}", header.channel_id),
        })?;
    let bad = |reason: String| RecordingError::BadMessage {
        topic: entry.topic.clone(),
        sequence: header.sequence,
        reason,
    };
    Ok(match entry.kind {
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
    })
}

impl<F: FnMut(Decoded) -> Result<(), RecordingError>> Visitor for Assembler<F> {
    fn record(&mut self, _offset: u64, record: Record<'_>) -> Result<(), RecordingError> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let entry = channel_entry(&self.schemas, &c)?;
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
pub(crate) fn check_blocks(
    groups: &[ChannelGroup],
    blocks: &[SampleBlock],
) -> Result<(), RecordingError> {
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
    let walk: Walk = scan::walk_bytes(bytes, &mut asm)?;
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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::Cursor;

    use super::*;
    use crate::recording::mcap_write::{RecordingOptions, RecordingWriter};
    use crate::recording::sample::{EventKind, SampleBlock};
    use crate::recording::testutil;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn round_trip_is_bit_for_bit() {
        let mut blocks = testutil::sim_blocks(0.2, 16, -5_000_000);
        // Awkward values: a NaN with a payload, -0.0, infinities, subnormals.
        blocks[0].values[0] = f64::from_bits(0x7ff4_0000_dead_beef);
        blocks[0].values[1] = -0.0;
        blocks[0].values[2] = f64::INFINITY;
        blocks[1].values[0] = f64::MIN_POSITIVE / 3.0;
        blocks[1].t_source_ns[0] = i64::MIN + 1;
        let mut serial = SampleBlock::new(1, 1 << 40, i64::MAX);
        serial.push_row(123_456_789_012, &[-1e300]);
        blocks.push(serial);
        let events = testutil::events();
        let bytes = testutil::write(&blocks, &events, RecordingOptions::default());

        let r = read_recording(&bytes).unwrap();
        assert_eq!(r.groups, testutil::groups());
        assert_eq!(r.meta, testutil::meta());
        assert_eq!(r.blocks.len(), blocks.len());
        for (got, want) in r.blocks.iter().zip(&blocks) {
            assert_eq!(got.group, want.group);
            assert_eq!(got.first_seq, want.first_seq);
            assert_eq!(got.t_host_ns, want.t_host_ns);
            assert_eq!(got.t_source_ns, want.t_source_ns);
            assert_eq!(bits(&got.values), bits(&want.values));
        }
        assert_eq!(r.events, events);
        assert_eq!(r.events[0].kind, EventKind::Drop);
    }

    #[test]
    fn every_compression_reads_back() {
        use crate::recording::mcap_write::Compression;
        let blocks = testutil::sim_blocks(0.3, 50, 0);
        for compression in [
            Compression::None,
            Compression::Lz4,
            Compression::Zstd { level: 3 },
        ] {
            let options = RecordingOptions {
                compression,
                ..Default::default()
            };
            let bytes = testutil::write(&blocks, &[], options);
            let r = read_recording(&bytes).unwrap();
            assert_eq!(r.blocks, blocks, "{compression:?}");
        }
    }

    #[test]
    fn writer_rejects_bad_blocks() {
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &testutil::groups(),
            &testutil::meta(),
            RecordingOptions::default(),
        )
        .unwrap();
        let mut b = SampleBlock::new(2, 0, 0);
        b.push_row(0, &[1.0]);
        assert!(matches!(
            w.write_block(&b),
            Err(RecordingError::UnknownGroup {
                group: 2,
                groups: 2
            })
        ));
        b.group = 0; // group 0 has three channels
        assert!(matches!(
            w.write_block(&b),
            Err(RecordingError::BlockShape {
                channels: 3,
                values: 1,
                ..
            })
        ));
        assert_eq!(w.stats().blocks, 0);
        w.finish().unwrap();
    }

    #[test]
    fn foreign_mcap_is_not_a_rigscope_recording() {
        let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
        let ch = w.add_channel(0, "/imu", "json", &BTreeMap::new()).unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
        let bytes = w.into_inner().into_inner();
        let err = read_recording(&bytes).unwrap_err();
        assert!(matches!(err, RecordingError::NotRigscope { .. }), "{err}");
        assert!(err.to_string().contains("not a rigscope recording"));

        // No channels at all, just no metadata: still foreign.
        let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
        w.finish().unwrap();
        let err = read_recording(&w.into_inner().into_inner()).unwrap_err();
        assert!(matches!(err, RecordingError::NotRigscope { .. }), "{err}");
    }

    #[test]
    fn bad_magic_names_offset_zero() {
        let mut bytes = testutil::write(&[], &[], RecordingOptions::default());
        bytes[1] = b'X';
        let err = read_recording(&bytes).unwrap_err();
        assert!(
            matches!(err, RecordingError::BadMagic { offset: 0 }),
            "{err}"
        );
        assert!(matches!(
            read_recording(b"hello world"),
            Err(RecordingError::BadMagic { offset: 0 })
        ));
    }

    #[test]
    fn truncation_and_bad_crc_name_offsets() {
        let blocks = testutil::sim_blocks(0.5, 20, 0);
        let bytes = testutil::write(&blocks, &[], RecordingOptions::default());
        let cut = bytes.len() - 100;
        match read_recording(&bytes[..cut]) {
            Err(RecordingError::Truncated {
                offset, available, ..
            }) => {
                assert!(offset < cut as u64);
                assert_eq!(offset + available, cut as u64);
            }
            other => panic!("expected Truncated, got {other:?}"),
        }
        // Flip one byte inside the first chunk's compressed data: the zstd
        // stream or the CRC catches it, at the chunk's offset.
        let mut damaged = bytes.clone();
        let chunk = find_opcode(&bytes, mcap::records::op::CHUNK).unwrap();
        damaged[chunk + 80] ^= 0x10;
        let err = read_recording(&damaged).unwrap_err();
        match err {
            RecordingError::BadChunkCrc { offset, .. }
            | RecordingError::BadRecord { offset, .. } => {
                assert_eq!(offset, chunk as u64)
            }
            other => panic!("expected a chunk error, got {other:?}"),
        }
    }

    /// Offset of the first top-level record with `opcode`.
    fn find_opcode(bytes: &[u8], opcode: u8) -> Option<usize> {
        let mut pos = 8;
        while pos + 9 <= bytes.len() {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().ok()?) as usize;
            if bytes[pos] == opcode {
                return Some(pos);
            }
            pos += 9 + len;
        }
        None
    }
}

#[cfg(test)]
mod fixture {
    use crate::recording::mcap_write::RecordingOptions;
    use crate::recording::testutil;

    /// Writes the cross-check fixture for `tests/data/check_mcap.py`:
    /// `RIGSCOPE_FIXTURE_OUT=tests/data/sample.mcap cargo test --lib write_fixture -- --ignored`
    #[test]
    #[ignore = "writes a file named by RIGSCOPE_FIXTURE_OUT"]
    fn write_fixture() {
        let path = std::env::var("RIGSCOPE_FIXTURE_OUT").expect("RIGSCOPE_FIXTURE_OUT");
        let mut blocks = testutil::sim_blocks(0.1, 10, 0);
        blocks[0].values[1] = -0.0;
        let bytes = testutil::write(&blocks, &testutil::events(), RecordingOptions::default());
        std::fs::write(path, bytes).unwrap();
    }

    /// The committed fixture still reads: the format has not drifted.
    #[test]
    fn committed_fixture_reads_back() {
        let bytes = include_bytes!("../../tests/data/sample.mcap");
        let r = super::read_recording(bytes).unwrap();
        assert_eq!(r.groups, testutil::groups());
        assert_eq!(r.meta, testutil::meta());
        let mut expected = testutil::sim_blocks(0.1, 10, 0);
        expected[0].values[1] = -0.0;
        assert_eq!(r.blocks, expected);
        assert_eq!(r.blocks[0].values[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.events, testutil::events());
    }
}
