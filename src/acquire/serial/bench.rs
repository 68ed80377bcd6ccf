//! Decode-rate benchmark of the line decoder, in memory (no port, no
//! clock inside the decoder; the clock here only times the run).

use super::lines::{DecoderConfig, HeaderMode, LineDecoder, Row, RowSink};
use crate::rig::{Channel, ChannelMapping, Delimiter, FieldRef, Origin, TimeUnit};

/// Counts rows and sums a value so the work cannot be optimised away.
struct Checksum {
    rows: usize,
    sum: f64,
}

impl RowSink for Checksum {
    fn row(&mut self, row: Row<'_>) {
        self.rows += 1;
        self.sum += row.values[0] + row.t_device_ns.unwrap_or(0) as f64;
    }
}

fn bench_channel(i: usize) -> Channel {
    Channel {
        name: format!("ch{i}"),
        quantity: "voltage".into(),
        unit: "V".into(),
        scale: 2.0,
        offset: 0.5,
        harvester: 0,
        description: String::new(),
        source: None,
        noise_rms: 0.0,
        resolution: 0.0,
        mapping: ChannelMapping {
            field: Some(FieldRef::Index(i)),
            ..ChannelMapping::default()
        },
        origin: Origin::Override {
            argument: "bench".into(),
        },
    }
}

/// Decode `lines` lines like `12.345678,0.0123,-9.81,3.3,0.5` (time in the
/// first field, four channels) fed in 4 KiB chunks; lines per second.
pub fn bench_lines(lines: usize) -> f64 {
    let mut text = Vec::with_capacity(lines * 32);
    for i in 0..lines {
        let t = i as f64 * 1e-3;
        let v = (i % 1000) as f64 * 1e-4;
        text.extend_from_slice(format!("{t:.6},{v:.4},-9.81,3.3,0.5\n").as_bytes());
    }
    let channels: Vec<Channel> = (1..5).map(bench_channel).collect();
    let config = DecoderConfig {
        stream: "bench".into(),
        origin: Origin::Override {
            argument: "bench".into(),
        },
        delimiter: Delimiter::Comma,
        header: HeaderMode::Absent,
        time_field: Some(FieldRef::Index(0)),
        time_unit: TimeUnit::S,
        resync_at_start: false,
    };
    let mut decoder = LineDecoder::new(config, &channels).expect("bench layout");
    let mut sink = Checksum { rows: 0, sum: 0.0 };
    let start = std::time::Instant::now();
    for chunk in text.chunks(4096) {
        decoder
            .feed(chunk, 0, &mut sink)
            .expect("bench lines decode");
    }
    let elapsed_s = start.elapsed().as_secs_f64();
    assert_eq!(sink.rows, lines, "every bench line decodes");
    std::hint::black_box(sink.sum);
    lines as f64 / elapsed_s.max(1e-9)
}

#[cfg(test)]
mod tests {
    /// `cargo test --release -- --ignored --nocapture bench_serial_lines`
    #[test]
    #[ignore = "benchmark: run in --release"]
    fn bench_serial_lines() {
        let rate = super::bench_lines(2_000_000);
        println!("serial line decode: {:.2} M lines/s", rate / 1e6);
    }
}
