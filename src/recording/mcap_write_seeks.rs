//! How often the writer moves the stream: every real seek of a
//! `BufWriter<File>` is a flush (a write) and an `lseek`.

use std::io::{self, Cursor, Seek, SeekFrom, Write};

use super::*;
use crate::recording::testutil;

/// A stream that counts the seeks that reach it.
struct Seeks {
    inner: Cursor<Vec<u8>>,
    seeks: usize,
}

impl Write for Seeks {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Seeks {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.seeks += 1;
        self.inner.seek(to)
    }
}

/// Before, `record`'s writer sent 12 seeks a chunk to the file (the
/// `mcap` writer's `stream_position()` calls among them); now a chunk
/// costs its two real seeks (back to the chunk's header, and to the
/// end), and the file reads back the same.
#[test]
fn a_chunk_costs_two_seeks_of_the_stream() {
    let options = RecordingOptions {
        chunk_interval_ns: 10_000_000,
        ..Default::default()
    };
    let stream = Seeks {
        inner: Cursor::new(Vec::new()),
        seeks: 0,
    };
    let blocks = testutil::sim_blocks(1.0, 5, 0);
    let mut w =
        RecordingWriter::new(stream, &testutil::groups(), &testutil::meta(), options).unwrap();
    for b in &blocks {
        w.write_block(b).unwrap();
    }
    let (stream, stats) = w.finish_with_stats().unwrap();
    assert_eq!(stats.chunks, 100);
    let per_chunk = stream.seeks as f64 / stats.chunks as f64;
    assert!(
        per_chunk <= 2.1,
        "{} seeks for {} chunks",
        stream.seeks,
        stats.chunks
    );
    assert_eq!(stats.bytes, stream.inner.get_ref().len() as u64);
    let rec = crate::recording::read_recording(stream.inner.get_ref()).unwrap();
    assert_eq!(rec.blocks, blocks);
}
