//! ASC and BLF read-and-decode throughput, for `rigscope bench` (never for
//! tests' timing). Writes the frames of [`super::bench::synthesise_log`]
//! as a Vector ASC log and as a BLF file (zlib containers of 128 KiB, as
//! python-can's BLFWriter writes them), in memory, then times only the
//! [`CanLogReader`] and the [`CanDecoder`]. Reading the clock is the point
//! of this file, so it is kept out of the readers.

use std::fmt::Write as _;
use std::io::Write as _;
use std::time::Instant;

use super::bench::{BENCH_DBC, DecodeBench, bench_channels, synthesise_log};
use super::candump::CandumpReader;
use super::decode::CanDecoder;
use super::frame::CanFrame;
use super::logs::{CanLogFormat, CanLogReader, len_to_dlc};

/// The benchmark's frames (one in four a 64-byte FD frame).
pub fn bench_frames(frames: usize) -> Vec<CanFrame> {
    let log = synthesise_log(frames);
    let mut r = CandumpReader::new(log.as_bytes());
    let mut out = Vec::with_capacity(frames);
    while let Ok(Some(f)) = r.next_frame() {
        out.push(f);
    }
    out
}

/// `frames` as an ASC log (hex base, absolute timestamps from the first).
pub fn write_asc(frames: &[CanFrame]) -> Vec<u8> {
    let mut s = String::with_capacity(frames.len() * 80);
    s.push_str("date Tue Nov 14 22:13:20.000 2023\nbase hex  timestamps absolute\ninternal events logged\n");
    s.push_str(
        "Begin Triggerblock Tue Nov 14 22:13:20.000 2023\n   0.000000 Start of measurement\n",
    );
    let t0 = frames.first().map_or(0, |f| f.t_ns);
    for f in frames {
        let t = f.t_ns - t0;
        let _ = write!(
            s,
            "{:4}.{:06} ",
            t / 1_000_000_000,
            t % 1_000_000_000 / 1000
        );
        let id = format!("{:X}{}", f.id, if f.extended { "x" } else { "" });
        if f.fd {
            let _ = write!(
                s,
                "CANFD   1 Rx {id:>9}  {} {} {:x} {:2}",
                u8::from(f.brs),
                u8::from(f.esi),
                len_to_dlc(f.len),
                f.len
            );
        } else {
            let _ = write!(s, "1  {id:<15} Rx   d {}", f.len);
        }
        for b in f.payload() {
            let _ = write!(s, " {b:02X}");
        }
        s.push('\n');
    }
    s.push_str("End TriggerBlock\n");
    s.into_bytes()
}

fn blf_object(out: &mut Vec<u8>, obj_type: u32, stamp_ns: u64, body: &[u8]) {
    let size = (32 + body.len()) as u32;
    out.extend_from_slice(b"LOBJ");
    out.extend_from_slice(&32u16.to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&size.to_le_bytes());
    out.extend_from_slice(&obj_type.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes()); // time stamps in ns
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&stamp_ns.to_le_bytes());
    out.extend_from_slice(body);
    out.extend(std::iter::repeat_n(0, size as usize % 4));
}

fn blf_container(out: &mut Vec<u8>, inner: &[u8]) {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(inner).expect("writes to memory");
    let packed = z.finish().expect("writes to memory");
    let size = (32 + packed.len()) as u32;
    out.extend_from_slice(b"LOBJ");
    out.extend_from_slice(&16u16.to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&size.to_le_bytes());
    out.extend_from_slice(&10u32.to_le_bytes());
    out.extend_from_slice(&2u16.to_le_bytes());
    out.extend_from_slice(&[0; 6]);
    out.extend_from_slice(&(inner.len() as u32).to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&packed);
    out.extend(std::iter::repeat_n(0, size as usize % 4));
}

/// `frames` as a BLF file: CAN_MESSAGE and CAN_FD_MESSAGE objects in
/// zlib-compressed containers of 128 KiB.
pub fn write_blf(frames: &[CanFrame]) -> Vec<u8> {
    let mut out = vec![0u8; 144];
    out[..4].copy_from_slice(b"LOGG");
    out[4..8].copy_from_slice(&144u32.to_le_bytes());
    // 2023-11-14 22:13:20.000 UTC: the synthesised log's start.
    for (k, v) in [2023u16, 11, 2, 14, 22, 13, 20, 0].iter().enumerate() {
        out[40 + 2 * k..42 + 2 * k].copy_from_slice(&v.to_le_bytes());
    }
    let t0 = 1_700_000_000_000_000_000i64;
    let mut inner = Vec::with_capacity(128 << 10);
    for f in frames {
        let stamp = (f.t_ns - t0).max(0) as u64;
        let id = f.id | if f.extended { 0x8000_0000 } else { 0 };
        let mut body = Vec::with_capacity(84);
        body.extend_from_slice(&1u16.to_le_bytes());
        if f.fd {
            body.extend_from_slice(&[0, len_to_dlc(f.len)]);
            body.extend_from_slice(&id.to_le_bytes());
            body.extend_from_slice(&[0; 6]);
            body.extend_from_slice(&[1 | u8::from(f.brs) << 1 | u8::from(f.esi) << 2, f.len]);
            body.extend_from_slice(&[0; 4]);
            body.extend_from_slice(&f.data);
            blf_object(&mut inner, 100, stamp, &body);
        } else {
            body.extend_from_slice(&[0, f.len]);
            body.extend_from_slice(&id.to_le_bytes());
            body.extend_from_slice(&f.data[..8]);
            blf_object(&mut inner, 1, stamp, &body);
        }
        if inner.len() >= 128 << 10 {
            blf_container(&mut out, &inner);
            inner.clear();
        }
    }
    if !inner.is_empty() {
        blf_container(&mut out, &inner);
    }
    out
}

/// Reads and decodes `frames` frames written as `format` (ASC or BLF).
pub fn bench_decode_log(format: CanLogFormat, frames: usize) -> DecodeBench {
    let fs = bench_frames(frames);
    let bytes = match format {
        CanLogFormat::Blf => write_blf(&fs),
        _ => write_asc(&fs),
    };
    drop(fs);
    let mut decoder =
        CanDecoder::new("bench", &bench_channels(), Some(BENCH_DBC)).expect("fixture DBC maps");
    let mut values = 0u64;
    let mut checksum = 0.0f64;
    let start = Instant::now();
    let mut reader = CanLogReader::new(format, bytes.as_slice());
    while let Ok(Some(f)) = reader.next_frame() {
        decoder.decode(&f.frame, |_, _, row| {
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
        log_bytes: bytes.len() as u64,
        seconds,
        frames_per_s: st.frames as f64 / seconds,
        mb_per_s: bytes.len() as f64 / seconds / 1e6,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asc_and_blf_carry_the_same_frames_as_the_candump_log() {
        let fs = bench_frames(2_000);
        for format in [CanLogFormat::Asc, CanLogFormat::Blf] {
            let bytes = match format {
                CanLogFormat::Blf => write_blf(&fs),
                _ => write_asc(&fs),
            };
            let mut r = CanLogReader::new(format, bytes.as_slice());
            let mut k = 0;
            while let Some(f) = r.next_frame().unwrap() {
                let want = &fs[k];
                assert_eq!(
                    (f.frame.id, f.frame.extended, f.frame.fd),
                    (want.id, want.extended, want.fd)
                );
                assert_eq!(f.frame.payload(), want.payload());
                if format == CanLogFormat::Blf {
                    assert_eq!(f.frame.t_ns, want.t_ns);
                } else {
                    assert_eq!(f.frame.t_ns, want.t_ns - fs[0].t_ns);
                }
                k += 1;
            }
            assert_eq!((k, r.report().rejected), (fs.len(), 0));
            let b = bench_decode_log(format, 2_000);
            assert_eq!((b.frames, b.rows), (2_000, 2_500));
        }
    }

    /// `cargo test --release -- --ignored --nocapture log_decode_rate`
    #[test]
    #[ignore = "benchmark: run in --release and read the figure"]
    fn log_decode_rate() {
        for format in [CanLogFormat::Asc, CanLogFormat::Blf] {
            let b = bench_decode_log(format, 2_000_000);
            println!("{}: {:.2} M frames/s", format.name(), b.frames_per_s / 1e6);
        }
    }
}
