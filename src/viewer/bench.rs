//! The live view's throughput: blocks pushed through [`RerunSink`] into an
//! `.rrd` file with decimation off (every sample reaches the file), derived
//! channels and spectra on. A measurement, not a test: nothing asserts on
//! it (see the `#[ignore]`d test that prints it).

use super::{RerunSink, ViewerOptions, ViewerTarget};
use crate::pipeline::Sink;
use crate::recording::{ChannelGroup, ChannelInfo, SampleBlock};
use std::time::{Duration, Instant};

/// Push `samples` values (4 channels at 10 kHz, blocks of 1000 rows)
/// through the sink into a temporary `.rrd`; returns samples per second,
/// counting from the first block to the end of `finish`.
pub fn bench_sink(samples: usize) -> f64 {
    let channels = 4;
    let group = ChannelGroup {
        name: "bench".into(),
        channels: vec![
            ChannelInfo::new("zb", "base_displacement", "m"),
            ChannelInfo::new("a", "top_acceleration", "m/s^2"),
            ChannelInfo::new("u", "voltage", "V"),
            ChannelInfo::new("f", "force", "N"),
        ],
    };
    let path = std::env::temp_dir().join(format!("rigscope-bench-{}.rrd", std::process::id()));
    let options = ViewerOptions {
        max_points_per_s: None,
        adapt_when_behind: false,
        // The file is local: let the queue be deep enough that nothing is
        // dropped, so that the figure is the full-rate one.
        queue: 1 << 16,
        flush_timeout: Duration::from_secs(600),
        loads_ohm: [("u".to_string(), 100.0)].into(),
        saved_computed_points_per_s: None,
        force: true,
        ..ViewerOptions::default()
    };
    let mut sink = RerunSink::new(&[group], &ViewerTarget::Save(path.clone()), &options)
        .expect("open bench rrd");
    let rows_per_block = 1000;
    let blocks = samples.div_ceil(rows_per_block * channels).max(1);
    let dt_ns = 100_000; // 10 kHz
    let start = Instant::now();
    for b in 0..blocks {
        let first = (b * rows_per_block) as u64;
        let mut block = SampleBlock::new(0, first, 0);
        for k in 0..rows_per_block {
            let i = b * rows_per_block + k;
            let t = i as f64 * 1e-4;
            let s = (2.0 * std::f64::consts::PI * 7.0 * t).sin();
            block.push_row(i as i64 * dt_ns, &[1e-3 * s, 9.81 * s, 0.5 * s, 20.0 * s]);
        }
        sink.write_block(&block).expect("bench block");
    }
    let done = sink.finish_view().expect("bench finish");
    let elapsed = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    assert_eq!(done.stats.points_dropped, 0, "the bench must not drop");
    (blocks * rows_per_block * channels) as f64 / elapsed
}

#[cfg(test)]
mod tests {
    /// `cargo test --release --lib viewer::bench -- --ignored --nocapture`
    #[test]
    #[ignore = "benchmark: run in release and read the figure"]
    fn print_sink_throughput() {
        let n = 20_000_000;
        let rate = super::bench_sink(n);
        println!("rerun sink: {rate:.0} samples/s ({n} samples, decimation off)");
    }
}
