//! The protobuf wire format of recorded messages, and the schema that
//! describes it, built without protoc or a build script.
//!
//! Why protobuf: a recording must decode from the file alone in third-party
//! tools. MCAP's `protobuf` schema encoding embeds a `FileDescriptorSet`,
//! which Foxglove, PlotJuggler and the Python `mcap-protobuf-support`
//! package turn into decoders with no other input. The format is also
//! compact and fast for our data: the bulk of a block is two packed fields,
//! `repeated sfixed64 t_ns` and `repeated double values`, which on the wire
//! are a length prefix followed by little-endian 8-byte words: nearly a
//! memcpy both ways. (JSON would be 3-4x larger and slow to parse; CDR or
//! flatbuffers would need an IDL parser in the reader.)
//!
//! The schema is proto2 so that `Event.group` has presence ("no group" and
//! "group 0" differ) without proto3's synthetic oneofs. Messages are
//! hand-encoded here; the decoder checks every length and skips unknown
//! fields, so it never panics on damaged data.

use prost::Message as _;
use prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FieldOptions, FileDescriptorProto, FileDescriptorSet,
    field_descriptor_proto::{Label, Type},
};

use super::sample::{Event, EventKind};

pub const SAMPLE_BLOCK_SCHEMA: &str = "rigscope.SampleBlock";
pub const EVENT_SCHEMA: &str = "rigscope.Event";
pub const SCHEMA_ENCODING: &str = "protobuf";
pub const MESSAGE_ENCODING: &str = "protobuf";

// Field numbers. Changing one breaks every recording made so far.
mod block_field {
    pub const GROUP: u32 = 1;
    pub const FIRST_SEQ: u32 = 2;
    pub const T_HOST_NS: u32 = 3;
    pub const T_NS: u32 = 4;
    pub const N_CHANNELS: u32 = 5;
    pub const VALUES: u32 = 6;
}
mod event_field {
    pub const T_NS: u32 = 1;
    pub const KIND: u32 = 2;
    pub const GROUP: u32 = 3;
    pub const COUNT: u32 = 4;
    pub const MESSAGE: u32 = 5;
}

const WIRE_VARINT: u32 = 0;
const WIRE_I64: u32 = 1;
const WIRE_LEN: u32 = 2;
const WIRE_I32: u32 = 5;

fn field(name: &str, number: u32, label: Label, ty: Type, packed: bool) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.to_string()),
        number: Some(number as i32),
        label: Some(label as i32),
        r#type: Some(ty as i32),
        json_name: None,
        options: packed.then(|| FieldOptions {
            packed: Some(true),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// The serialized `FileDescriptorSet` for `rigscope/recording.proto`, used
/// as the schema data of both schemas.
pub fn descriptor_set() -> Vec<u8> {
    use Label::{Optional, Repeated};
    let block = DescriptorProto {
        name: Some("SampleBlock".into()),
        field: vec![
            field("group", block_field::GROUP, Optional, Type::String, false),
            field(
                "first_seq",
                block_field::FIRST_SEQ,
                Optional,
                Type::Uint64,
                false,
            ),
            field(
                "t_host_ns",
                block_field::T_HOST_NS,
                Optional,
                Type::Sfixed64,
                false,
            ),
            field("t_ns", block_field::T_NS, Repeated, Type::Sfixed64, true),
            field(
                "n_channels",
                block_field::N_CHANNELS,
                Optional,
                Type::Uint32,
                false,
            ),
            field("values", block_field::VALUES, Repeated, Type::Double, true),
        ],
        ..Default::default()
    };
    let mut kind = field("kind", event_field::KIND, Optional, Type::Enum, false);
    kind.type_name = Some(".rigscope.EventKind".into());
    let event = DescriptorProto {
        name: Some("Event".into()),
        field: vec![
            field("t_ns", event_field::T_NS, Optional, Type::Sfixed64, false),
            kind,
            field("group", event_field::GROUP, Optional, Type::Uint32, false),
            field("count", event_field::COUNT, Optional, Type::Uint64, false),
            field(
                "message",
                event_field::MESSAGE,
                Optional,
                Type::String,
                false,
            ),
        ],
        ..Default::default()
    };
    let mut values = vec![EnumValueDescriptorProto {
        name: Some("UNKNOWN".into()),
        number: Some(0),
        options: None,
    }];
    values.extend(EventKind::ALL.iter().map(|k| EnumValueDescriptorProto {
        name: Some(k.proto_name().into()),
        number: Some(k.number() as i32),
        options: None,
    }));
    let kinds = EnumDescriptorProto {
        name: Some("EventKind".into()),
        value: values,
        ..Default::default()
    };
    let file = FileDescriptorProto {
        name: Some("rigscope/recording.proto".into()),
        package: Some("rigscope".into()),
        message_type: vec![block, event],
        enum_type: vec![kinds],
        syntax: Some("proto2".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_tag(out: &mut Vec<u8>, field: u32, wire: u32) {
    put_varint(out, u64::from((field << 3) | wire));
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_tag(out, field, WIRE_LEN);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// Encodes a sample block into `out` (cleared first), reusing its capacity.
pub fn encode_block(
    out: &mut Vec<u8>,
    group_name: &str,
    first_seq: u64,
    t_host_ns: i64,
    t_ns: &[i64],
    n_channels: u32,
    values: &[f64],
) {
    out.clear();
    out.reserve(32 + group_name.len() + 8 * (t_ns.len() + values.len()));
    put_bytes(out, block_field::GROUP, group_name.as_bytes());
    put_tag(out, block_field::FIRST_SEQ, WIRE_VARINT);
    put_varint(out, first_seq);
    put_tag(out, block_field::T_HOST_NS, WIRE_I64);
    out.extend_from_slice(&t_host_ns.to_le_bytes());
    if !t_ns.is_empty() {
        put_tag(out, block_field::T_NS, WIRE_LEN);
        put_varint(out, 8 * t_ns.len() as u64);
        put_words(out, t_ns.iter().map(|t| t.to_le_bytes()), t_ns.len());
    }
    put_tag(out, block_field::N_CHANNELS, WIRE_VARINT);
    put_varint(out, u64::from(n_channels));
    if !values.is_empty() {
        put_tag(out, block_field::VALUES, WIRE_LEN);
        put_varint(out, 8 * values.len() as u64);
        put_words(
            out,
            values.iter().map(|v| v.to_bits().to_le_bytes()),
            values.len(),
        );
    }
}

/// Appends `n` 8-byte words: one resize and a loop the compiler turns into
/// a copy, instead of a capacity check per word (the encoder's main cost).
fn put_words(out: &mut Vec<u8>, words: impl Iterator<Item = [u8; 8]>, n: usize) {
    let start = out.len();
    out.resize(start + 8 * n, 0);
    for (dst, w) in out[start..].chunks_exact_mut(8).zip(words) {
        dst.copy_from_slice(&w);
    }
}

pub fn encode_event(out: &mut Vec<u8>, e: &Event) {
    out.clear();
    put_tag(out, event_field::T_NS, WIRE_I64);
    out.extend_from_slice(&e.t_ns.to_le_bytes());
    put_tag(out, event_field::KIND, WIRE_VARINT);
    put_varint(out, e.kind.number());
    if let Some(g) = e.group {
        put_tag(out, event_field::GROUP, WIRE_VARINT);
        put_varint(out, u64::from(g));
    }
    put_tag(out, event_field::COUNT, WIRE_VARINT);
    put_varint(out, e.count);
    put_bytes(out, event_field::MESSAGE, e.message.as_bytes());
}

/// A decoded `rigscope.SampleBlock` message.
#[derive(Debug, Default, PartialEq)]
pub struct WireBlock {
    pub group_name: String,
    pub first_seq: u64,
    pub t_host_ns: i64,
    pub t_ns: Vec<i64>,
    pub n_channels: u32,
    pub values: Vec<f64>,
}

/// One field as read off the wire.
enum Value<'a> {
    Varint(u64),
    I64([u8; 8]),
    Len(&'a [u8]),
    I32,
}

/// A bounds-checked protobuf field reader.
struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    fn varint(&mut self) -> Result<u64, String> {
        let mut v: u64 = 0;
        for shift in (0..64).step_by(7) {
            let byte = *self
                .buf
                .get(self.pos)
                .ok_or_else(|| format!("varint runs past the end at byte {}", self.pos))?;
            self.pos += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(format!(
            "varint longer than 10 bytes before byte {}",
            self.pos
        ))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| format!("field of {n} bytes at byte {} runs past the end", self.pos))?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn next_field(&mut self) -> Option<Result<(u32, Value<'a>), String>> {
        if self.pos >= self.buf.len() {
            return None;
        }
        Some(self.read_field())
    }

    fn read_field(&mut self) -> Result<(u32, Value<'a>), String> {
        let key = self.varint()?;
        let number =
            u32::try_from(key >> 3).map_err(|_| format!("field number {} too large", key >> 3))?;
        let value = match (key & 7) as u32 {
            WIRE_VARINT => Value::Varint(self.varint()?),
            WIRE_I64 => {
                let b = self.take(8)?;
                let mut w = [0u8; 8];
                w.copy_from_slice(b);
                Value::I64(w)
            }
            WIRE_LEN => {
                let n =
                    usize::try_from(self.varint()?).map_err(|_| "length overflows".to_string())?;
                Value::Len(self.take(n)?)
            }
            WIRE_I32 => {
                self.take(4)?;
                Value::I32
            }
            w => return Err(format!("unsupported wire type {w} for field {number}")),
        };
        Ok((number, value))
    }
}

fn words<'a>(
    bytes: &'a [u8],
    what: &str,
) -> Result<impl ExactSizeIterator<Item = [u8; 8]> + 'a, String> {
    if !bytes.len().is_multiple_of(8) {
        return Err(format!(
            "packed {what} has {} bytes, not a multiple of 8",
            bytes.len()
        ));
    }
    Ok(bytes.chunks_exact(8).map(|c| {
        let mut w = [0u8; 8];
        w.copy_from_slice(c);
        w
    }))
}

fn string(bytes: &[u8], what: &str) -> Result<String, String> {
    String::from_utf8(bytes.to_vec()).map_err(|e| format!("{what} is not UTF-8: {e}"))
}

fn wrong(number: u32) -> String {
    format!("field {number} has an unexpected wire type")
}

pub fn decode_block(buf: &[u8]) -> Result<WireBlock, String> {
    let mut b = WireBlock::default();
    let mut f = Fields { buf, pos: 0 };
    while let Some(next) = f.next_field() {
        let (number, value) = next?;
        match (number, value) {
            (block_field::GROUP, Value::Len(s)) => b.group_name = string(s, "group")?,
            (block_field::FIRST_SEQ, Value::Varint(v)) => b.first_seq = v,
            (block_field::T_HOST_NS, Value::I64(w)) => b.t_host_ns = i64::from_le_bytes(w),
            (block_field::T_NS, Value::Len(s)) => {
                let w = words(s, "t_ns")?;
                b.t_ns.reserve(w.len());
                b.t_ns.extend(w.map(i64::from_le_bytes))
            }
            (block_field::T_NS, Value::I64(w)) => b.t_ns.push(i64::from_le_bytes(w)),
            (block_field::N_CHANNELS, Value::Varint(v)) => {
                b.n_channels = u32::try_from(v).map_err(|_| format!("n_channels {v} too large"))?
            }
            (block_field::VALUES, Value::Len(s)) => {
                let w = words(s, "values")?;
                b.values.reserve(w.len());
                b.values
                    .extend(w.map(|w| f64::from_bits(u64::from_le_bytes(w))))
            }
            (block_field::VALUES, Value::I64(w)) => {
                b.values.push(f64::from_bits(u64::from_le_bytes(w)))
            }
            (1..=6, _) => return Err(wrong(number)),
            _ => {} // unknown field: skipped, as protobuf readers must
        }
    }
    Ok(b)
}

pub fn decode_event(buf: &[u8]) -> Result<Event, String> {
    let mut e = Event {
        t_ns: 0,
        kind: EventKind::Info,
        group: None,
        count: 0,
        message: String::new(),
    };
    let mut kind = None;
    let mut f = Fields { buf, pos: 0 };
    while let Some(next) = f.next_field() {
        let (number, value) = next?;
        match (number, value) {
            (event_field::T_NS, Value::I64(w)) => e.t_ns = i64::from_le_bytes(w),
            (event_field::KIND, Value::Varint(v)) => {
                kind = Some(
                    EventKind::from_number(v).ok_or_else(|| format!("unknown event kind {v}"))?,
                )
            }
            (event_field::GROUP, Value::Varint(v)) => {
                e.group = Some(u16::try_from(v).map_err(|_| format!("event group {v} too large"))?)
            }
            (event_field::COUNT, Value::Varint(v)) => e.count = v,
            (event_field::MESSAGE, Value::Len(s)) => e.message = string(s, "message")?,
            (1..=5, _) => return Err(wrong(number)),
            _ => {}
        }
    }
    e.kind = kind.ok_or("event has no kind")?;
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_round_trips_bit_for_bit() {
        let values = [
            f64::from_bits(0x7ff8_dead_beef_0001),
            -0.0,
            1.5,
            f64::NEG_INFINITY,
        ];
        let t = [i64::MIN, -1, 0, i64::MAX];
        let mut buf = Vec::new();
        encode_block(&mut buf, "serial0", u64::MAX, -7, &t, 1, &values);
        let b = decode_block(&buf).unwrap();
        assert_eq!(b.group_name, "serial0");
        assert_eq!(b.first_seq, u64::MAX);
        assert_eq!(b.t_host_ns, -7);
        assert_eq!(b.t_ns, t);
        assert_eq!(b.n_channels, 1);
        let bits: Vec<u64> = b.values.iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, values.map(f64::to_bits));
    }

    #[test]
    fn block_decodes_with_prost_reflection_free_check() {
        // The descriptor parses back with prost and names both messages.
        let set = FileDescriptorSet::decode(&descriptor_set()[..]).unwrap();
        let names: Vec<_> = set.file[0].message_type.iter().map(|m| m.name()).collect();
        assert_eq!(names, ["SampleBlock", "Event"]);
        assert_eq!(set.file[0].package(), "rigscope");
    }

    #[test]
    fn event_round_trips_with_and_without_group() {
        let mut buf = Vec::new();
        for group in [None, Some(0), Some(7)] {
            let e = Event {
                t_ns: -5,
                kind: EventKind::Reconnect,
                group,
                count: 3,
                message: "port back".into(),
            };
            encode_event(&mut buf, &e);
            assert_eq!(decode_event(&buf).unwrap(), e);
        }
    }

    #[test]
    fn truncated_or_garbage_messages_are_errors() {
        let mut buf = Vec::new();
        encode_block(&mut buf, "g", 1, 2, &[1, 2], 1, &[1.0, 2.0]);
        for cut in 0..buf.len() {
            // Every strict prefix is either an error or a shorter valid message.
            if let Ok(b) = decode_block(&buf[..cut]) {
                assert!(b.values.len() < 2 || b.t_ns.len() < 2);
            }
        }
        assert!(decode_block(&[0xff; 11]).is_err());
        assert!(decode_event(&[]).is_err(), "an event needs a kind");
    }
}
