//! Write throughput of the MCAP sink, for benchmarks (never for tests: no
//! test asserts on time). It builds simulated blocks first, then times only
//! the writer: encoding, compression and chunking into a `Cursor<Vec<u8>>`.
//! Reading the clock is the point of this file, so it is kept out of the
//! rest of the module.

use std::io::Cursor;
use std::time::Instant;

use serde::Serialize;

use super::mcap_write::{Compression, RecordingMeta, RecordingOptions, RecordingWriter};
use super::sample::{ChannelGroup, ChannelInfo, SampleBlock};

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchFigures {
    /// Values written (rows times channels).
    pub samples: u64,
    pub rows: u64,
    pub blocks: u64,
    pub chunks: u64,
    pub bytes_out: u64,
    pub seconds: f64,
    pub samples_per_s: f64,
    /// Raw sample data (8-byte values and timestamps) per second, in MB/s.
    pub mb_per_s: f64,
    /// Raw sample bytes over file bytes.
    pub compression_ratio: f64,
}

/// A 16-bit ADC at 10 kHz: a few sines plus a little deterministic noise,
/// quantised and scaled, as real sensor channels are.
fn simulated_blocks(channels: usize, block_rows: usize, count: usize) -> Vec<SampleBlock> {
    let mut noise = 0x2545_f491_4f6c_dd1du64;
    let mut blocks = Vec::with_capacity(count);
    for k in 0..count {
        let mut b = SampleBlock::new(0, (k * block_rows) as u64, 0);
        b.values.reserve(channels * block_rows);
        for r in 0..block_rows {
            let t = (k * block_rows + r) as f64 * 1e-4;
            b.t_source_ns.push((t * 1e9) as i64);
            for c in 0..channels {
                noise ^= noise << 13;
                noise ^= noise >> 7;
                noise ^= noise << 17;
                let f = 3.0 + c as f64 * 1.7;
                let x = (std::f64::consts::TAU * f * t).sin() * 20_000.0 + (noise % 7) as f64;
                b.values.push(x.round() * 1.0e-4);
            }
        }
        blocks.push(b);
    }
    blocks
}

/// Writes `samples` values in blocks of `block_rows` rows of `channels`
/// channels with zstd level 1, and measures the rate.
pub fn bench_write(samples: u64, channels: usize, block_rows: usize) -> BenchFigures {
    bench_write_with(
        samples,
        channels,
        block_rows,
        Compression::Zstd { level: 1 },
    )
}

pub fn bench_write_with(
    samples: u64,
    channels: usize,
    block_rows: usize,
    compression: Compression,
) -> BenchFigures {
    let (channels, block_rows) = (channels.max(1), block_rows.max(1));
    let group = ChannelGroup {
        name: "bench".into(),
        channels: (0..channels)
            .map(|c| ChannelInfo::new(&format!("ch{c}"), "voltage", "V"))
            .collect(),
    };
    let templates = simulated_blocks(channels, block_rows, 64);
    let per_block = (channels * block_rows) as u64;
    let n_blocks = samples.div_ceil(per_block);
    let span_ns = 64 * block_rows as i64 * 100_000;
    let options = RecordingOptions {
        compression,
        ..Default::default()
    };
    let out = Cursor::new(Vec::with_capacity((samples * 4) as usize));
    let mut w = RecordingWriter::new(out, &[group], &RecordingMeta::default(), options)
        .expect("writer on memory");
    let mut block = templates[0].clone();
    let start = Instant::now();
    for k in 0..n_blocks {
        let template = &templates[(k % 64) as usize];
        let lap = (k / 64) as i64 * span_ns;
        block.first_seq = k * block_rows as u64;
        block.t_host_ns = template.t_source_ns[0] + lap;
        block.values.clone_from(&template.values);
        block.t_source_ns.clear();
        block
            .t_source_ns
            .extend(template.t_source_ns.iter().map(|t| t + lap));
        w.write_block(&block).expect("write to memory");
    }
    let (_, stats) = w.finish_with_stats().expect("finish to memory");
    let seconds = start.elapsed().as_secs_f64().max(1e-9);
    let raw = (stats.samples_written + stats.rows_written) as f64 * 8.0;
    BenchFigures {
        samples: stats.samples_written,
        rows: stats.rows_written,
        blocks: stats.blocks,
        chunks: stats.chunks,
        bytes_out: stats.bytes,
        seconds,
        samples_per_s: stats.samples_written as f64 / seconds,
        mb_per_s: raw / seconds / 1e6,
        compression_ratio: raw / stats.bytes.max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_writes_what_it_claims() {
        let f = bench_write(10_000, 4, 100);
        assert_eq!(f.samples, 10_000);
        assert_eq!(f.rows, 2_500);
        assert_eq!(f.blocks, 25);
        assert!(f.bytes_out > 0);
    }

    /// The figure for the brief: run with
    /// `cargo test --release --lib recording::bench -- --ignored --nocapture`.
    #[test]
    #[ignore = "benchmark: prints throughput, asserts nothing about time"]
    fn print_write_throughput() {
        for (channels, rows) in [(4, 1000), (8, 1000), (8, 250), (16, 1000)] {
            for compression in [
                Compression::Zstd { level: 1 },
                Compression::Lz4,
                Compression::None,
            ] {
                let f = bench_write_with(50_000_000, channels, rows, compression);
                println!(
                    "{channels:>2} ch x {rows:>4} rows {compression:?}: {:>6.1} M samples/s, {:>6.1} MB/s raw, ratio {:.2}, {} chunks",
                    f.samples_per_s / 1e6,
                    f.mb_per_s,
                    f.compression_ratio,
                    f.chunks
                );
            }
        }
    }
}
