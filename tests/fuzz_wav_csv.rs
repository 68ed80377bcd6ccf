//! Seeded fuzzing of the WAV and CSV readers: hundreds of mutations of
//! the third-party corpus files (bit flips, cuts, forged sizes, inserted
//! chunks, random bytes). Every case must end in an error or in counted
//! rejections, never a panic or a hang (the inputs are in memory and every
//! read is bounded by them).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rigscope::acquire::serial::fields::header_channels;
use rigscope::acquire::serial::{DecoderConfig, LineDecoder, RowBuffer};
use rigscope::acquire::wav::WavDecoder;
use rigscope::rig::{Channel, ChannelMapping, Delimiter, FieldRef, Origin, TimeUnit};
use std::io::Cursor;
use std::path::Path;

fn origin() -> Origin {
    Origin::Override {
        argument: "fuzz".into(),
    }
}

fn channel(name: &str, mapping: ChannelMapping) -> Channel {
    Channel {
        name: name.into(),
        quantity: "signal".into(),
        unit: String::new(),
        scale: 1.0,
        offset: 0.0,
        harvester: 0,
        description: String::new(),
        source: None,
        noise_rms: 0.0,
        resolution: 0.0,
        mapping,
        origin: origin(),
    }
}

fn wav_channels() -> Vec<Channel> {
    (0..2)
        .map(|w| {
            channel(
                &format!("c{w}"),
                ChannelMapping {
                    wav_channel: Some(w),
                    full_scale: Some(1.0),
                    ..Default::default()
                },
            )
        })
        .collect()
}

fn corpus_files(dir: &str, ext: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/corpus")
        .join(dir);
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    paths.sort();
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// One random mutation of `b`.
fn mutate(rng: &mut ChaCha8Rng, mut b: Vec<u8>) -> Vec<u8> {
    for _ in 0..rng.random_range(1..4) {
        let len = b.len().max(1);
        match rng.random_range(0..7) {
            0 => {
                let i = rng.random_range(0..len);
                if let Some(x) = b.get_mut(i) {
                    *x ^= 1 << rng.random_range(0..8);
                }
            }
            1 => b.truncate(rng.random_range(0..len)),
            2 => {
                // A forged 32-bit size or count at a random aligned place.
                let i = rng.random_range(0..len) & !3;
                let v: u32 = match rng.random_range(0..4) {
                    0 => 0,
                    1 => u32::MAX,
                    2 => rng.random_range(0..64),
                    _ => rng.random(),
                };
                for (k, byte) in v.to_le_bytes().iter().enumerate() {
                    if let Some(x) = b.get_mut(i + k) {
                        *x = *byte;
                    }
                }
            }
            3 => {
                let i = rng.random_range(0..=b.len());
                let junk: Vec<u8> = (0..rng.random_range(0..40)).map(|_| rng.random()).collect();
                b.splice(i..i, junk);
            }
            4 => {
                // An extra chunk with a random (maybe odd, maybe huge) size.
                let i = rng.random_range(0..=b.len());
                let mut chunk = b"JUNK".to_vec();
                let size: u32 = rng.random_range(0..20);
                chunk.extend_from_slice(&size.to_le_bytes());
                chunk.extend((0..size).map(|_| rng.random::<u8>()));
                b.splice(i..i, chunk);
            }
            5 => {
                let i = rng.random_range(0..len);
                let j = rng.random_range(0..len);
                if i < b.len() && j < b.len() {
                    b.swap(i, j);
                }
            }
            _ => {
                let i = rng.random_range(0..len);
                if let Some(x) = b.get_mut(i) {
                    *x = rng.random();
                }
            }
        }
    }
    b
}

/// Read a whole WAV; Err(message) or the frames read.
fn read_wav(bytes: &[u8]) -> Result<u64, String> {
    let mut d = WavDecoder::open(Cursor::new(bytes), "fuzz.wav", &wav_channels()[..1], "wav")
        .map_err(|e| e.to_string())?;
    let mut rows = 0u64;
    while let Some(b) = d.next_block(0, 257, 0, 0).map_err(|e| e.to_string())? {
        rows += b.rows() as u64;
        assert!(rows <= bytes.len() as u64, "more frames than bytes");
    }
    let r = d.input();
    assert!(r.rejected <= 1 && r.rejected <= r.read, "{r:?}");
    assert_eq!(r.read - r.rejected, rows);
    Ok(rows)
}

#[test]
fn mutated_wavs_give_errors_or_frames_never_panics() {
    let seeds = corpus_files("hound", "wav")
        .into_iter()
        .chain(corpus_files("scipy", "wav"))
        .chain(corpus_files("hound/fuzz", "wav"))
        .collect::<Vec<_>>();
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let (mut errors, mut read) = (0, 0);
    for case in 0..1500 {
        let base = seeds[case % seeds.len()].clone();
        let bytes = mutate(&mut rng, base);
        match read_wav(&bytes) {
            Ok(_) => read += 1,
            Err(e) => {
                assert!(
                    e.starts_with("fuzz.wav: ") || e.contains("wav_channel"),
                    "{e}"
                );
                errors += 1;
            }
        }
    }
    eprintln!("1500 mutated WAVs: {read} read, {errors} refused");
    assert!(read > 100 && errors > 100, "{read} read, {errors} refused");
}

#[test]
fn random_bytes_behind_a_wav_header_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..300 {
        let mut b = b"RIFF\xff\xff\xff\xffWAVE".to_vec();
        b.extend((0..rng.random_range(0..200)).map(|_| rng.random::<u8>()));
        if rng.random_bool(0.5) {
            // A plausible fmt chunk, then noise.
            let fmt: [u8; 24] = [
                b'f',
                b'm',
                b't',
                b' ',
                16,
                0,
                0,
                0,
                1,
                0,
                2,
                0,
                0x44,
                0xAC,
                0,
                0,
                0x10,
                0xB1,
                2,
                0,
                4,
                0,
                rng.random_range(1..70),
                0,
            ];
            b.splice(12..12, fmt);
        }
        let _ = read_wav(&b);
    }
}

fn csv_decoder() -> LineDecoder {
    let config = DecoderConfig::csv_file(
        "fuzz.csv",
        origin(),
        Delimiter::Auto,
        FieldRef::Index(0),
        TimeUnit::S,
    );
    let chans = [
        channel(
            "a",
            ChannelMapping {
                field: Some(FieldRef::Index(1)),
                ..Default::default()
            },
        ),
        channel(
            "b",
            ChannelMapping {
                field: Some(FieldRef::Index(2)),
                ..Default::default()
            },
        ),
    ];
    LineDecoder::new(config, &chans).unwrap()
}

#[test]
fn mutated_csvs_count_every_line_never_panic() {
    let gistemp = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/corpus/scipy/GLB.Ts+dSST.csv"),
    )
    .unwrap();
    let body = gistemp.splitn(2, |&b| b == b'\n').nth(1).unwrap().to_vec();
    let mut plain = b"\xEF\xBB\xBFt,a,b\r\n".to_vec();
    for k in 0..200 {
        plain.extend(format!("{}.{k:03},{k},{}\r\n", k / 10, k * 2).bytes());
    }
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut rejected, mut layout_errors) = (0u64, 0);
    for case in 0..600 {
        let base = if case % 2 == 0 { &body } else { &plain };
        let bytes = mutate(&mut rng, base.clone());
        let mut d = csv_decoder();
        let mut rows = RowBuffer::default();
        // Random chunking, as a port or a file read would cut it.
        let mut at = 0;
        let mut result = Ok(());
        while at < bytes.len() && result.is_ok() {
            let n = rng.random_range(1..300).min(bytes.len() - at);
            result = d.feed(&bytes[at..at + n], 0, &mut rows);
            at += n;
        }
        if result.is_ok() {
            result = d.finish(0, &mut rows);
        }
        match result {
            Err(e) => {
                assert!(e.to_string().contains("fuzz.csv"), "{e}");
                layout_errors += 1;
            }
            Ok(()) => {
                let s = d.stats();
                let r = d.input_report();
                assert_eq!(r.read, s.lines_ok + r.rejected);
                assert_eq!(r.rejected, s.error_lines());
                assert_eq!(rows.t_host_ns.len() as u64, s.lines_ok);
                let taken = d.take_rejected();
                assert_eq!(taken.len() as u64, r.rejected.min(100));
                for item in &taken {
                    assert!(item.location.starts_with("line "), "{item:?}");
                    // 60 characters, each at most a 4-character `\xNN` escape.
                    assert!(item.excerpt.chars().count() <= 4 * 60 + 3, "{item:?}");
                }
                rejected += r.rejected;
            }
        }
        let _ = header_channels(
            &bytes,
            false,
            "fuzz.csv",
            Delimiter::Auto,
            &FieldRef::Index(0),
            &[],
            &[],
            "csv",
            &origin(),
        );
    }
    eprintln!("600 mutated CSVs: {rejected} lines rejected, {layout_errors} layout errors");
    assert!(rejected > 300, "{rejected}");
}
