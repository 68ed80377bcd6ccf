//! The RIFF/WAVE container, read the way libsndfile reads it: `RIFF`
//! (little-endian), `RIFX` (big-endian) and `RF64` (64-bit sizes from its
//! `ds64` chunk); `fmt ` as PCMWAVEFORMAT (16 bytes), WAVEFORMATEX (18 or
//! more) or WAVE_FORMAT_EXTENSIBLE (40); integer PCM of 1 to 32 bits,
//! IEEE float of 32 or 64 bits, G.711 u-law and A-law. Chunks other than
//! `fmt `, `ds64` and `data` are skipped, odd sizes padded; the samples
//! start at `data` and are decoded here one container at a time.
//!
//! Samples are read from their container as it is (the spec left-justifies
//! fewer valid bits in a wider container, so a 24-bit sample in a 32-bit
//! container is the 32-bit integer), each container width by libsndfile's
//! rule: `ceil(bits_per_sample / 8)` bytes, whatever `block_align` says.
//! Pure: generic over `Read`, owns no paths; every length read from the
//! file is bounded before it is used (nothing is allocated from one).

use crate::acquire::report::excerpt;
use std::io::{self, Read};

/// Longest `fmt ` chunk read into memory; the rest is skipped.
const FMT_KEEP: usize = 64;
/// The KSDATAFORMAT_SUBTYPE GUID tail shared by PCM, float, A-law, u-law.
const GUID_TAIL: [u8; 8] = [0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71];

/// A WAV stream that cannot be read, with where and why.
#[derive(Debug, thiserror::Error)]
pub enum RiffError {
    #[error("reading failed at byte {offset}")]
    Io {
        offset: u64,
        #[source]
        source: io::Error,
    },
    #[error("not a WAV file: it starts with \"{found}\", not RIFF, RIFX or RF64")]
    NotRiff { found: String },
    #[error("a RIFF file of form \"{found}\", not WAVE")]
    NotWave { found: String },
    #[error("the file ends at byte {offset}, inside {what}")]
    Ends { offset: u64, what: String },
    #[error("no data chunk: the file ends at byte {offset}{after}")]
    NoData { offset: u64, after: String },
    #[error("the data chunk (byte {offset}) comes before the fmt chunk")]
    DataBeforeFmt { offset: u64 },
    #[error("an RF64 file without a ds64 chunk before its data (byte {offset})")]
    NoDs64 { offset: u64 },
    #[error("the fmt chunk has {size} bytes; it needs at least {needs}")]
    ShortFmt { size: u64, needs: u64 },
    #[error("unsupported WAV format: {format}")]
    Unsupported { format: String },
    #[error("invalid fmt chunk: {what}")]
    Invalid { what: String },
}

/// The outer container.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// `RIFF`, little-endian.
    Riff,
    /// `RIFX`, big-endian.
    Rifx,
    /// `RF64` (EBU Tech 3306), little-endian with 64-bit sizes.
    Rf64,
}

/// Which `fmt ` structure the file carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Header {
    PcmWaveFormat,
    WaveFormatEx,
    Extensible,
}

/// How samples are coded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Integer PCM: unsigned for 1-byte containers, else two's complement.
    Pcm,
    Float,
    ULaw,
    ALaw,
}

/// Everything the header says about the samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WavFormat {
    pub container: Container,
    pub header: Header,
    pub encoding: Encoding,
    pub channels: u16,
    pub sample_rate: u32,
    /// `wBitsPerSample` as written (the container for EXTENSIBLE).
    pub bits_per_sample: u16,
    /// EXTENSIBLE's `wValidBitsPerSample` (0 when absent or not given).
    pub valid_bits: u16,
    /// The container read per sample, bytes.
    pub sample_bytes: usize,
    pub block_align: u16,
    /// File offset of the first sample.
    pub data_offset: u64,
    /// The data chunk's size as declared; `None`: to the end of the file
    /// (a size of 0 or 0xFFFFFFFF without ds64, as streaming writers leave).
    pub data_bytes: Option<u64>,
}

impl WavFormat {
    pub fn big_endian(&self) -> bool {
        self.container == Container::Rifx
    }

    /// Bytes of one interleaved frame.
    pub fn frame_bytes(&self) -> usize {
        self.sample_bytes * usize::from(self.channels)
    }

    /// Whole frames the data chunk declares.
    pub fn frames(&self) -> Option<u64> {
        self.data_bytes.map(|b| b / self.frame_bytes() as u64)
    }

    /// "24-bit integer PCM (valid bits 24 of 32), WAVE_FORMAT_EXTENSIBLE, RIFF".
    pub fn describe(&self) -> String {
        let coding = match self.encoding {
            Encoding::Pcm if self.sample_bytes == 1 => "unsigned integer PCM",
            Encoding::Pcm => "integer PCM",
            Encoding::Float => "IEEE float",
            Encoding::ULaw => "u-law",
            Encoding::ALaw => "A-law",
        };
        let valid = match self.valid_bits {
            v if v != 0 && v < self.bits_per_sample => {
                format!(" ({v} valid bits, left-justified)")
            }
            _ => String::new(),
        };
        let header = match self.header {
            Header::PcmWaveFormat => "PCMWAVEFORMAT",
            Header::WaveFormatEx => "WAVEFORMATEX",
            Header::Extensible => "WAVE_FORMAT_EXTENSIBLE",
        };
        let container = match self.container {
            Container::Riff => "RIFF",
            Container::Rifx => "RIFX (big-endian)",
            Container::Rf64 => "RF64",
        };
        format!(
            "{}-bit {coding}{valid} in {}-byte containers, {header}, {container}",
            self.bits_per_sample, self.sample_bytes
        )
    }

    /// One sample from its `sample_bytes` container, normalised as
    /// libsndfile reads to double: integers over 2^(container bits - 1)
    /// (unsigned bytes about 128), floats as stored, G.711 through its
    /// 16-bit linear value.
    pub fn sample(&self, b: &[u8]) -> f64 {
        let be = self.big_endian();
        match self.encoding {
            Encoding::ULaw => f64::from(ulaw(b[0])) / 32768.0,
            Encoding::ALaw => f64::from(alaw(b[0])) / 32768.0,
            Encoding::Pcm if self.sample_bytes == 1 => (f64::from(b[0]) - 128.0) / 128.0,
            Encoding::Pcm => {
                let n = self.sample_bytes;
                let push = |v: u32, x: &u8| (v << 8) | u32::from(*x);
                let v = match be {
                    true => b[..n].iter().fold(0, push),
                    false => b[..n].iter().rev().fold(0, push),
                };
                // Left-align in 32 bits, then the sign comes for free.
                let v = (v << (32 - 8 * n)) as i32;
                f64::from(v) / 2147483648.0
            }
            Encoding::Float if self.sample_bytes == 4 => {
                let a = [b[0], b[1], b[2], b[3]];
                f64::from(if be {
                    f32::from_be_bytes(a)
                } else {
                    f32::from_le_bytes(a)
                })
            }
            Encoding::Float => {
                let a = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
                if be {
                    f64::from_be_bytes(a)
                } else {
                    f64::from_le_bytes(a)
                }
            }
        }
    }
}

/// G.711 u-law to 16-bit linear (as libsndfile's table).
pub fn ulaw(byte: u8) -> i16 {
    let u = !byte;
    let t = ((i32::from(u & 0x0F) << 3) + 0x84) << ((u & 0x70) >> 4);
    (if u & 0x80 != 0 { 0x84 - t } else { t - 0x84 }) as i16
}

/// G.711 A-law to 16-bit linear (as libsndfile's table).
pub fn alaw(byte: u8) -> i16 {
    let a = byte ^ 0x55;
    let mut t = i32::from(a & 0x0F) << 4;
    match (a & 0x70) >> 4 {
        0 => t += 8,
        1 => t += 0x108,
        seg => t = (t + 0x108) << (seg - 1),
    }
    (if a & 0x80 != 0 { t } else { -t }) as i16
}

/// A reader that knows its offset.
pub struct Counting<R> {
    pub inner: R,
    pub offset: u64,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.offset += n as u64;
        Ok(n)
    }
}

impl<R: Read> Counting<R> {
    /// Fill `buf`; the bytes read (fewer only at the end of the file).
    pub fn fill(&mut self, buf: &mut [u8]) -> Result<usize, RiffError> {
        let mut got = 0;
        while got < buf.len() {
            match self.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(source) => {
                    return Err(RiffError::Io {
                        offset: self.offset,
                        source,
                    });
                }
            }
        }
        Ok(got)
    }

    fn exact(&mut self, buf: &mut [u8], what: impl FnOnce() -> String) -> Result<(), RiffError> {
        if self.fill(buf)? < buf.len() {
            return Err(RiffError::Ends {
                offset: self.offset,
                what: what(),
            });
        }
        Ok(())
    }

    /// Skip `n` bytes; the bytes skipped (fewer only at the end).
    fn skip(&mut self, n: u64) -> Result<u64, RiffError> {
        let start = self.offset;
        io::copy(&mut self.by_ref().take(n), &mut io::sink()).map_err(|source| RiffError::Io {
            offset: start,
            source,
        })
    }
}

fn u16_at(b: &[u8], i: usize, be: bool) -> u16 {
    let a = [b[i], b[i + 1]];
    if be {
        u16::from_be_bytes(a)
    } else {
        u16::from_le_bytes(a)
    }
}

fn u32_at(b: &[u8], i: usize, be: bool) -> u32 {
    let a = [b[i], b[i + 1], b[i + 2], b[i + 3]];
    if be {
        u32::from_be_bytes(a)
    } else {
        u32::from_le_bytes(a)
    }
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

/// The header up to the first sample; the reader is left at `data`.
/// Also returns notes on what the header says oddly (for the user).
pub fn read_header<R: Read>(r: &mut Counting<R>) -> Result<(WavFormat, Vec<String>), RiffError> {
    let mut head = [0u8; 12];
    let got = r.fill(&mut head)?;
    let container = match &head[..4.min(got)] {
        b"RIFF" => Container::Riff,
        b"RIFX" => Container::Rifx,
        b"RF64" => Container::Rf64,
        other => {
            return Err(RiffError::NotRiff {
                found: excerpt(other),
            });
        }
    };
    if got < 12 {
        return Err(RiffError::Ends {
            offset: r.offset,
            what: "the RIFF header".into(),
        });
    }
    if &head[8..12] != b"WAVE" {
        return Err(RiffError::NotWave {
            found: excerpt(&head[8..12]),
        });
    }
    let be = container == Container::Rifx;
    let mut notes = Vec::new();
    let mut fmt: Option<(Vec<u8>, u64)> = None;
    let mut ds64_data: Option<u64> = None;
    loop {
        let mut ch = [0u8; 8];
        let start = r.offset;
        let got = r.fill(&mut ch)?;
        if got < 8 {
            let after = match got {
                0 => String::new(),
                _ => format!(", inside a chunk header at byte {start}"),
            };
            return Err(RiffError::NoData {
                offset: r.offset,
                after,
            });
        }
        let id = [ch[0], ch[1], ch[2], ch[3]];
        let size = u64::from(u32_at(&ch, 4, be));
        match &id {
            b"data" => {
                let Some((f, fmt_size)) = fmt else {
                    return Err(RiffError::DataBeforeFmt { offset: start });
                };
                let data_bytes = match (container, size) {
                    (Container::Rf64, 0xFFFF_FFFF) => {
                        Some(ds64_data.ok_or(RiffError::NoDs64 { offset: start })?)
                    }
                    (_, 0 | 0xFFFF_FFFF) => {
                        notes.push(format!(
                            "the data chunk declares {size} bytes (a writer that never \
                             finished its header); read to the end of the file"
                        ));
                        None
                    }
                    _ => Some(size),
                };
                let format = parse_fmt(&f, fmt_size, container, r.offset, data_bytes, &mut notes)?;
                return Ok((format, notes));
            }
            b"fmt " => {
                let keep = (size as usize).min(FMT_KEEP);
                let mut f = vec![0u8; keep];
                r.exact(&mut f, || {
                    format!("the fmt chunk ({size} bytes from byte {start})")
                })?;
                let rest = size - keep as u64;
                if r.skip(rest + (size & 1))? < rest {
                    return Err(RiffError::Ends {
                        offset: r.offset,
                        what: format!("the fmt chunk ({size} bytes from byte {start})"),
                    });
                }
                fmt = Some((f, size));
            }
            b"ds64" if container == Container::Rf64 => {
                let mut d = [0u8; 24];
                if size < 24 {
                    return Err(RiffError::Invalid {
                        what: format!("a ds64 chunk of {size} bytes (needs 24)"),
                    });
                }
                r.exact(&mut d, || format!("the ds64 chunk at byte {start}"))?;
                ds64_data = Some(u64_at(&d, 8));
                r.skip(size - 24 + (size & 1))?;
            }
            _ => {
                let padded = size + (size & 1);
                let skipped = r.skip(padded)?;
                // A missing pad byte at the very end is no loss.
                if skipped < size {
                    return Err(RiffError::NoData {
                        offset: r.offset,
                        after: format!(
                            ", inside chunk \"{}\" ({size} bytes from byte {start})",
                            excerpt(&id)
                        ),
                    });
                }
            }
        }
    }
}

/// The sample layout from the `fmt ` chunk's bytes (`f`, at most
/// [`FMT_KEEP`] of its `size`).
fn parse_fmt(
    f: &[u8],
    size: u64,
    container: Container,
    data_offset: u64,
    data_bytes: Option<u64>,
    notes: &mut Vec<String>,
) -> Result<WavFormat, RiffError> {
    let be = container == Container::Rifx;
    if f.len() < 16 {
        return Err(RiffError::ShortFmt { size, needs: 16 });
    }
    let tag = u16_at(f, 0, be);
    let channels = u16_at(f, 2, be);
    let sample_rate = u32_at(f, 4, be);
    let block_align = u16_at(f, 12, be);
    let bits = u16_at(f, 14, be);
    let (header, code, valid_bits) = if tag == 0xFFFE {
        if f.len() < 40 {
            return Err(RiffError::ShortFmt { size, needs: 40 });
        }
        let valid = u16_at(f, 18, be);
        let data1 = u32_at(f, 24, be);
        let (d2, d3) = (u16_at(f, 28, be), u16_at(f, 30, be));
        if data1 > 0xFFFF || d2 != 0 || d3 != 0x0010 || f[32..40] != GUID_TAIL {
            return Err(RiffError::Unsupported {
                format: format!(
                    "WAVE_FORMAT_EXTENSIBLE with sub-format GUID {}",
                    f[24..40]
                        .iter()
                        .map(|b| format!("{b:02x}"))
                        .collect::<String>()
                ),
            });
        }
        (Header::Extensible, data1 as u16, valid)
    } else if f.len() < 18 {
        (Header::PcmWaveFormat, tag, 0)
    } else {
        (Header::WaveFormatEx, tag, 0)
    };
    let encoding = match code {
        0x0001 => Encoding::Pcm,
        0x0003 => Encoding::Float,
        0x0006 => Encoding::ALaw,
        0x0007 => Encoding::ULaw,
        other => {
            return Err(RiffError::Unsupported {
                format: format!("{} (format tag 0x{other:04X})", tag_name(other)),
            });
        }
    };
    if channels == 0 {
        return Err(RiffError::Invalid {
            what: "0 channels".into(),
        });
    }
    if sample_rate == 0 {
        return Err(RiffError::Invalid {
            what: "a sample rate of 0 Hz".into(),
        });
    }
    let sample_bytes = match encoding {
        Encoding::ULaw | Encoding::ALaw => 1,
        _ => usize::from(bits).div_ceil(8),
    };
    match (encoding, bits) {
        (_, 0) => {
            return Err(RiffError::Invalid {
                what: "0 bits per sample".into(),
            });
        }
        (Encoding::Pcm, 33..) => {
            return Err(RiffError::Unsupported {
                format: format!("{bits}-bit integer PCM (at most 32 bits are read)"),
            });
        }
        (Encoding::Float, b) if b != 32 && b != 64 => {
            return Err(RiffError::Unsupported {
                format: format!("{bits}-bit IEEE float (32 or 64 bits are read)"),
            });
        }
        _ => {}
    }
    if valid_bits > bits {
        return Err(RiffError::Invalid {
            what: format!("{valid_bits} valid bits in {bits}-bit containers"),
        });
    }
    let frame = sample_bytes * usize::from(channels);
    if usize::from(block_align) != frame {
        notes.push(format!(
            "block align {block_align} does not match {channels} channel(s) of {sample_bytes} \
             byte(s); samples read as {sample_bytes}-byte containers, as libsndfile does"
        ));
    }
    Ok(WavFormat {
        container,
        header,
        encoding,
        channels,
        sample_rate,
        bits_per_sample: bits,
        valid_bits,
        sample_bytes,
        block_align,
        data_offset,
        data_bytes,
    })
}

/// The name of a WAVE format tag that is not read.
fn tag_name(tag: u16) -> &'static str {
    match tag {
        0x0000 => "unknown format",
        0x0002 => "Microsoft ADPCM",
        0x0011 => "IMA ADPCM",
        0x0031 => "GSM 6.10",
        0x0040 | 0x0045 => "G.721/G.726 ADPCM",
        0x0050 => "MPEG audio",
        0x0055 => "MP3",
        0x0092 => "Dolby AC-3",
        0x0161..=0x0163 => "Windows Media Audio",
        0x1610 => "AAC",
        0xF1AC => "FLAC",
        _ => "a compressed or unknown format",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A RIFF file of `chunks` (id, body), sizes filled in, odd ones padded.
    fn riff(chunks: &[(&[u8; 4], Vec<u8>)]) -> Vec<u8> {
        let mut body = b"WAVE".to_vec();
        for (id, data) in chunks {
            body.extend_from_slice(*id);
            body.extend_from_slice(&(data.len() as u32).to_le_bytes());
            body.extend_from_slice(data);
            if data.len() % 2 == 1 {
                body.push(0);
            }
        }
        let mut out = b"RIFF".to_vec();
        out.extend_from_slice(&(body.len() as u32).to_le_bytes());
        out.extend(body);
        out
    }

    fn pcm16_fmt(channels: u16) -> Vec<u8> {
        let mut f = Vec::new();
        for v in [1u16, channels] {
            f.extend_from_slice(&v.to_le_bytes());
        }
        f.extend_from_slice(&8000u32.to_le_bytes());
        f.extend_from_slice(&(16000 * u32::from(channels)).to_le_bytes());
        for v in [2 * channels, 16] {
            f.extend_from_slice(&v.to_le_bytes());
        }
        f
    }

    #[test]
    fn odd_chunks_are_padded_and_skipped_before_and_after_fmt() {
        let bytes = riff(&[
            (b"JUNK", vec![1, 2, 3]),
            (b"fmt ", pcm16_fmt(1)),
            (b"LIST", vec![9; 5]),
            (b"data", vec![0x00, 0x40, 0x00, 0xC0]),
            (b"afsp", vec![7]),
        ]);
        let mut r = Counting {
            inner: &bytes[..],
            offset: 0,
        };
        let (f, notes) = read_header(&mut r).unwrap();
        assert!(notes.is_empty(), "{notes:?}");
        assert_eq!(
            (f.header, f.encoding, f.sample_bytes),
            (Header::PcmWaveFormat, Encoding::Pcm, 2)
        );
        assert_eq!(
            (f.data_offset, f.data_bytes, f.frames()),
            (70, Some(4), Some(2))
        );
        assert_eq!(f.sample(&[0x00, 0x40]), 0.5);
        assert_eq!(f.sample(&[0x00, 0xC0]), -0.5);
        assert!(
            f.describe()
                .starts_with("16-bit integer PCM in 2-byte containers")
        );
    }

    #[test]
    fn refusals_say_which_format() {
        let mut adpcm = pcm16_fmt(1);
        adpcm[0] = 2;
        let mut float16 = pcm16_fmt(1);
        float16[0] = 3;
        let cases: [(Vec<u8>, &str); 4] = [
            (
                riff(&[(b"fmt ", adpcm), (b"data", vec![0; 4])]),
                "Microsoft ADPCM (format tag 0x0002)",
            ),
            (
                riff(&[(b"fmt ", float16), (b"data", vec![0; 4])]),
                "16-bit IEEE float",
            ),
            (riff(&[(b"data", vec![0; 4])]), "comes before the fmt chunk"),
            (b"RIFX\0\0\0\x04AIFF".to_vec(), "form \"AIFF\", not WAVE"),
        ];
        for (bytes, says) in cases {
            let mut r = Counting {
                inner: &bytes[..],
                offset: 0,
            };
            let e = read_header(&mut r).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn g711_matches_the_reference_values() {
        // libsndfile's tables: u-law 0x8B -> 20860, 0x83 -> 29052, 0xFF -> 0.
        assert_eq!(ulaw(0x8B), 20860);
        assert_eq!(ulaw(0x83), 29052);
        assert_eq!(ulaw(0xFF), 0);
        assert_eq!(ulaw(0x7F), 0);
        assert_eq!(ulaw(0x00), -32124);
        assert_eq!(alaw(0xD5), 8);
        assert_eq!(alaw(0x55), -8);
        assert_eq!(alaw(0xAA), 32256);
        assert_eq!(alaw(0x2A), -32256);
    }
}
