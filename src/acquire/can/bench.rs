//! Parse-and-decode throughput, for benchmarks (never for tests: no test
//! asserts on time). Synthesises a candump log in memory from four messages
//! of the fixture DBC (tests/data/can/rig.dbc, embedded), then times only
//! the [`CandumpReader`] and the [`CanDecoder`]. Reading the clock is the
//! point of this file, so it is kept out of the rest of the module.

use std::fmt::Write as _;
use std::time::Instant;

use super::candump::CandumpReader;
use super::decode::CanDecoder;
use crate::rig::{Channel, ChannelMapping, Origin};

/// The fixture DBC: Shaker (classic, Intel and Motorola signals),
/// StrutForce (extended id), Displacement (multiplexed), HarvesterBlock
/// (64-byte CAN FD).
pub const BENCH_DBC: &str = include_str!("../../../tests/data/can/rig.dbc");

/// What one run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodeBench {
    pub frames: u64,
    pub rows: u64,
    /// Values decoded (rows times channels).
    pub values: u64,
    pub log_bytes: u64,
    pub seconds: f64,
    pub frames_per_s: f64,
    pub mb_per_s: f64,
}

const SIGNALS: [&str; 14] = [
    "Shaker.Voltage",
    "Shaker.TopAccel",
    "Shaker.Armed",
    "Shaker.Counter",
    "StrutForce.Force",
    "StrutForce.Temperature",
    "Displacement.Page",
    "Displacement.TopDisp",
    "Displacement.BottomDisp",
    "Displacement.Relative",
    "HarvesterBlock.Sample0",
    "HarvesterBlock.Energy",
    "HarvesterBlock.Current",
    "HarvesterBlock.Sample31",
];

pub(crate) fn bench_channels() -> Vec<Channel> {
    SIGNALS
        .iter()
        .map(|s| Channel {
            name: (*s).to_string(),
            quantity: "voltage".into(),
            unit: "V".into(),
            scale: 1.0,
            offset: 0.0,
            harvester: 0,
            description: String::new(),
            source: None,
            noise_rms: 0.0,
            resolution: 0.0,
            mapping: ChannelMapping {
                dbc_signal: Some((*s).to_string()),
                ..ChannelMapping::default()
            },
            origin: Origin::Override {
                argument: "bench".into(),
            },
        })
        .collect()
}

/// A candump log of `frames` frames cycling through the four messages
/// (one in four is the 64-byte FD frame, as a harvester block stream).
pub fn synthesise_log(frames: usize) -> String {
    let mut log = String::with_capacity(frames * 60);
    let mut x = 0x2545_f491_4f6c_dd1du64;
    for k in 0..frames {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let t_us = 1_700_000_000_000_000u64 + k as u64 * 250;
        let _ = write!(log, "({}.{:06}) can0 ", t_us / 1_000_000, t_us % 1_000_000);
        let _ = match k % 4 {
            0 => write!(log, "100#{:016X}", x),
            1 => write!(log, "18FF1010#{:016X}", x),
            2 => write!(log, "200#{:02X}{:014X}", (k / 4) % 2, x >> 8),
            _ => {
                let _ = write!(log, "300##1");
                for i in 0..8 {
                    let _ = write!(log, "{:016X}", x.rotate_left(i * 8));
                }
                Ok(())
            }
        };
        log.push_str(" R\n");
    }
    log
}

/// Parses and decodes a synthesised log of `frames` frames; the rate.
pub fn bench_decode(frames: usize) -> DecodeBench {
    let log = synthesise_log(frames);
    let mut decoder =
        CanDecoder::new("bench", &bench_channels(), Some(BENCH_DBC)).expect("fixture DBC maps");
    let mut values = 0u64;
    let mut checksum = 0.0f64;
    let start = Instant::now();
    let mut reader = CandumpReader::new(log.as_bytes());
    while let Ok(Some(frame)) = reader.next_frame() {
        decoder.decode(&frame, |_, _, row| {
            values += row.len() as u64;
            checksum += row[0];
        });
    }
    let seconds = start.elapsed().as_secs_f64().max(1e-9);
    std::hint::black_box(checksum);
    let st = decoder.stats();
    DecodeBench {
        frames: st.frames,
        rows: st.rows,
        values,
        log_bytes: log.len() as u64,
        seconds,
        frames_per_s: st.frames as f64 / seconds,
        mb_per_s: log.len() as f64 / seconds / 1e6,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_decodes_what_it_claims() {
        let b = bench_decode(4_000);
        assert_eq!(b.frames, 4_000);
        // Shaker, StrutForce, HarvesterBlock: one row each; Displacement:
        // the plain group (Page) and one multiplexed page.
        assert_eq!(b.rows, 5_000);
        assert_eq!(b.values, 1_000 * (4 + 2 + 1 + 4) + 500 + 500 * 2);
    }

    /// `cargo test --release -- --ignored --nocapture bench_decode_rate`
    #[test]
    #[ignore = "benchmark: run in --release and read the figure"]
    fn bench_decode_rate() {
        let b = bench_decode(2_000_000);
        println!(
            "candump parse+decode: {:.2} M frames/s, {:.0} MB/s of log, {} frames, {} values in {:.3} s",
            b.frames_per_s / 1e6,
            b.mb_per_s,
            b.frames,
            b.values,
            b.seconds
        );
    }
}
