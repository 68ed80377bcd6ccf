//! Fixtures for the recording tests: two channel groups, metadata, a
//! simulated 1 kHz source, and a helper that writes them to memory.

use std::collections::BTreeMap;
use std::io::Cursor;

use super::mcap_write::{RecordingMeta, RecordingOptions, RecordingWriter};
use super::sample::{ChannelGroup, ChannelInfo, Event, EventKind, SampleBlock};

pub fn groups() -> Vec<ChannelGroup> {
    let mut v = ChannelInfo::new("v_coil", "voltage", "V");
    v.scale = 0.001_f64.sqrt();
    v.offset = -1e-300;
    v.description = "coil voltage, \"quoted\"".into();
    vec![
        ChannelGroup {
            name: "sim".into(),
            channels: vec![
                ChannelInfo::new("z_base", "base_displacement", "m"),
                ChannelInfo::new("a_top", "top_acceleration", "m/s^2"),
                v,
            ],
        },
        ChannelGroup {
            name: "serial0".into(),
            channels: vec![ChannelInfo::new("f", "force", "N")],
        },
    ]
}

pub fn meta() -> RecordingMeta {
    RecordingMeta {
        rig_toml: "name = \"quarter\"\n[model]\nm1_kg = 1.5\n".into(),
        rig_name: "quarter".into(),
        rigscope_version: "0.1.0-test".into(),
        command_line: vec!["rigscope".into(), "record".into(), "--rate=1k".into()],
        start_time_ns: 1_700_000_000_123_456_789,
        extra: BTreeMap::from([("operator".to_string(), "ada".to_string())]),
    }
}

/// `seconds` of group 0 at 1 kHz in blocks of `block_rows` rows, starting
/// at source time `t0_ns`.
pub fn sim_blocks(seconds: f64, block_rows: usize, t0_ns: i64) -> Vec<SampleBlock> {
    let rows = (seconds * 1000.0).round() as u64;
    let mut blocks = Vec::new();
    let mut b = SampleBlock::new(0, 0, t0_ns);
    for seq in 0..rows {
        let t = t0_ns + seq as i64 * 1_000_000;
        let x = seq as f64 * 1e-3;
        b.push_row(t, &[(x * 7.0).sin(), (x * 3.0).cos() * 9.81, x - 0.5]);
        if b.rows() == block_rows {
            let next = SampleBlock::new(0, seq + 1, t + 1_000_000 + 250_000);
            blocks.push(std::mem::replace(&mut b, next));
        }
    }
    if b.rows() > 0 {
        blocks.push(b);
    }
    blocks
}

pub fn write(blocks: &[SampleBlock], events: &[Event], options: RecordingOptions) -> Vec<u8> {
    let mut w =
        RecordingWriter::new(Cursor::new(Vec::new()), &groups(), &meta(), options).expect("writer");
    for b in blocks {
        w.write_block(b).expect("block");
    }
    for e in events {
        w.write_event(e).expect("event");
    }
    w.finish().expect("finish").into_inner()
}

pub fn events() -> Vec<Event> {
    vec![
        Event::drop(5_000_000, 1, 10, 19),
        Event {
            t_ns: -3,
            kind: EventKind::Info,
            group: None,
            count: 0,
            message: "négatif".into(),
        },
    ]
}

/// A deterministic xorshift generator, so fuzz-style tests are seeded.
pub struct XorShift(pub u64);

impl XorShift {
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }
}

/// Cut `bytes` (a written recording) halfway through its `n`-th chunk
/// and put the writer's placeholder length (all ones) in that chunk's
/// header, as a file still being written looks on disk.
pub fn cut_inside_chunk_being_written(bytes: &mut Vec<u8>, n: usize) {
    let mut pos = 8;
    let mut chunks = 0;
    loop {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == mcap::records::op::CHUNK {
            chunks += 1;
            if chunks == n {
                bytes.truncate(pos + 9 + len / 2);
                bytes[pos + 1..pos + 9].copy_from_slice(&u64::MAX.to_le_bytes());
                return;
            }
        }
        pos += 9 + len;
    }
}
