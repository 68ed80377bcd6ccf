//! Multichannel WAV files as DAQ front ends export them: integer (8 to 32
//! bit) or float samples, each channel scaled by its full-scale value from
//! the rig (`wav_channel`, `full_scale`), then the channel's `scale` and
//! `offset`. Generic over `Read`; owns no paths (the caller names the
//! stream for messages). The container is read by [`riff`]; a file cut
//! short keeps its whole frames and says where its data ends, in an event
//! and in the [`InputReport`].

pub mod riff;

use crate::acquire::report::InputReport;
use crate::recording::{ChannelGroup, ChannelInfo, Event, EventKind, SampleBlock};
use crate::rig::Channel;
use riff::{Counting, RiffError, WavFormat};
use std::io::Read;

#[derive(Debug, thiserror::Error)]
pub enum WavError {
    #[error("{origin}: channel `{channel}` maps wav_channel = {wav_channel}, but the file has {channels} channel(s) (0 to {last})", last = channels.saturating_sub(1))]
    NoSuchChannel {
        origin: String,
        channel: String,
        wav_channel: usize,
        channels: u16,
    },
    #[error(
        "{origin}: channel `{channel}` maps a wav_channel but has no full_scale (the engineering value at digital full scale)"
    )]
    NoFullScale { origin: String, channel: String },
    #[error("no channel of the rig maps a wav_channel")]
    NoChannels,
    /// The container or its samples cannot be read.
    #[error("{stream}: {source}")]
    Riff {
        stream: String,
        #[source]
        source: RiffError,
    },
}

/// One rig channel read from the file.
#[derive(Clone, Debug)]
struct Mapped {
    wav_channel: usize,
    /// Engineering units per normalised unit (full_scale * scale).
    gain: f64,
    offset: f64,
}

/// Decodes a WAV stream into blocks of one channel group.
pub struct WavDecoder<R: Read> {
    reader: Counting<R>,
    format: WavFormat,
    stream: String,
    /// Data bytes not yet read (`None`: to the end of the file).
    remaining: Option<u64>,
    done: bool,
    mapped: Vec<Mapped>,
    group: ChannelGroup,
    next_row: u64,
    frame: Vec<f64>,
    raw: Vec<u8>,
    last_t_ns: i64,
    events: Vec<Event>,
    input: InputReport,
}

impl<R: Read> WavDecoder<R> {
    /// Open the stream and map the rig's channels that name a
    /// `wav_channel`; messages call the stream "the WAV input" (see
    /// [`WavDecoder::open`]).
    pub fn new(
        reader: R,
        channels: &[Channel],
        group_name: &str,
    ) -> Result<WavDecoder<R>, WavError> {
        Self::open(reader, "the WAV input", channels, group_name)
    }

    /// As [`WavDecoder::new`], with `stream` (usually the path) naming the
    /// input in errors, events and the report.
    pub fn open(
        reader: R,
        stream: &str,
        channels: &[Channel],
        group_name: &str,
    ) -> Result<WavDecoder<R>, WavError> {
        let mut reader = Counting {
            inner: reader,
            offset: 0,
        };
        let riff = |source| WavError::Riff {
            stream: stream.to_string(),
            source,
        };
        let (format, notes) = riff::read_header(&mut reader).map_err(riff)?;
        let mut mapped = Vec::new();
        let mut infos = Vec::new();
        for ch in channels {
            let Some(w) = ch.mapping.wav_channel else {
                continue;
            };
            if w >= usize::from(format.channels) {
                return Err(WavError::NoSuchChannel {
                    origin: ch.origin.to_string(),
                    channel: ch.name.clone(),
                    wav_channel: w,
                    channels: format.channels,
                });
            }
            let full_scale = ch.mapping.full_scale.ok_or_else(|| WavError::NoFullScale {
                origin: ch.origin.to_string(),
                channel: ch.name.clone(),
            })?;
            mapped.push(Mapped {
                wav_channel: w,
                gain: full_scale * ch.scale,
                offset: ch.offset,
            });
            let mut info = ChannelInfo::new(&ch.name, &ch.quantity, &ch.unit);
            info.scale = ch.scale;
            info.offset = ch.offset;
            info.description = format!(
                "wav channel {w}, full scale {full_scale} {} ({})",
                ch.unit,
                format.describe()
            );
            infos.push(info);
        }
        if mapped.is_empty() {
            return Err(WavError::NoChannels);
        }
        let group = ChannelGroup {
            name: group_name.to_string(),
            channels: infos,
        };
        let events = notes
            .into_iter()
            .map(|n| Event {
                t_ns: 0,
                kind: EventKind::Info,
                group: None,
                count: 0,
                message: format!("{stream}: {n}"),
            })
            .collect();
        let input = InputReport {
            format: "wav".into(),
            ..Default::default()
        };
        Ok(WavDecoder {
            reader,
            remaining: format.data_bytes,
            raw: vec![0; format.frame_bytes()],
            frame: vec![0.0; usize::from(format.channels)],
            format,
            stream: stream.to_string(),
            done: false,
            mapped,
            group,
            next_row: 0,
            last_t_ns: 0,
            events,
            input,
        })
    }

    pub fn rate_hz(&self) -> f64 {
        f64::from(self.format.sample_rate)
    }

    pub fn group(&self) -> &ChannelGroup {
        &self.group
    }

    /// What the header says about the samples.
    pub fn format(&self) -> &WavFormat {
        &self.format
    }

    /// Frames left in the file, as its header declares them (a file cut
    /// short has fewer; one streamed without sizes: 0).
    pub fn frames(&self) -> u64 {
        let frame = self.format.frame_bytes() as u64;
        self.remaining.map_or(0, |b| b / frame)
    }

    /// Frames read so far and what could not be read.
    pub fn input(&self) -> &InputReport {
        &self.input
    }

    /// Notes and warnings since the last call: header oddities (Info) and
    /// where a file cut short ends (ParseError).
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The next up to `rows` frames as a block (`t0_ns` is the time of
    /// frame 0); None at the end of the file.
    pub fn next_block(
        &mut self,
        group: u16,
        rows: usize,
        t0_ns: i64,
        host_ns: i64,
    ) -> Result<Option<SampleBlock>, WavError> {
        let mut block = SampleBlock::new(group, self.next_row, host_ns);
        let mut row = vec![0.0; self.mapped.len()];
        let dt_ns = 1e9 / self.rate_hz();
        for _ in 0..rows {
            if !self.read_frame()? {
                break;
            }
            for (r, m) in row.iter_mut().zip(&self.mapped) {
                *r = self.frame[m.wav_channel] * m.gain + m.offset;
            }
            let t = t0_ns + (self.next_row as f64 * dt_ns).round() as i64;
            self.last_t_ns = t;
            block.push_row(t, &row);
            self.next_row += 1;
        }
        Ok((block.rows() > 0).then_some(block))
    }

    /// One interleaved frame, normalised to full scale 1. False at the end
    /// of the data (a short file is noted, not an error).
    fn read_frame(&mut self) -> Result<bool, WavError> {
        if self.done {
            return Ok(false);
        }
        let need = self.raw.len() as u64;
        if let Some(left) = self.remaining
            && left < need
        {
            self.done = true;
            if left > 0 {
                self.note(
                    EventKind::Info,
                    format!(
                        "the data chunk ends {left} byte(s) into a frame of {need} at byte                          {}; those bytes are ignored",
                        self.reader.offset
                    ),
                );
            }
            return Ok(false);
        }
        let got = self
            .reader
            .fill(&mut self.raw)
            .map_err(|source| WavError::Riff {
                stream: self.stream.clone(),
                source,
            })?;
        if got < self.raw.len() {
            self.done = true;
            if self.remaining.is_some() || got > 0 {
                self.cut_short(got);
            }
            return Ok(false);
        }
        self.remaining = self.remaining.map(|r| r - need);
        self.input.read += 1;
        let n = self.format.sample_bytes;
        for (c, v) in self.frame.iter_mut().enumerate() {
            *v = self.format.sample(&self.raw[c * n..(c + 1) * n]);
        }
        Ok(true)
    }

    /// The file ended `got` bytes into a frame (or before a declared one).
    fn cut_short(&mut self, got: usize) {
        let end = self.reader.offset;
        let declared = self
            .format
            .data_bytes
            .map_or(String::new(), |b| format!(" of the {b} declared"));
        let reason = format!(
            "the file ends at byte {end}, inside the data chunk: {} data byte(s){declared};              {} whole frame(s) kept",
            end - self.format.data_offset,
            self.next_row
        );
        self.input.read += 1;
        self.input
            .reject(format!("byte {end}"), &self.raw[..got], reason.clone());
        self.note(EventKind::ParseError, reason);
    }

    fn note(&mut self, kind: EventKind, message: String) {
        self.events.push(Event {
            t_ns: self.last_t_ns,
            kind,
            group: None,
            count: u64::from(kind == EventKind::ParseError),
            message: format!("{}: {message}", self.stream),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{ChannelMapping, Origin};
    use std::io::Cursor;

    fn channel(
        name: &str,
        wav: usize,
        full_scale: Option<f64>,
        scale: f64,
        offset: f64,
    ) -> Channel {
        Channel {
            name: name.into(),
            quantity: "top_acceleration".into(),
            unit: "m/s^2".into(),
            scale,
            offset,
            harvester: 0,
            description: String::new(),
            source: None,
            noise_rms: 0.0,
            resolution: 0.0,
            mapping: ChannelMapping {
                wav_channel: Some(wav),
                full_scale,
                ..Default::default()
            },
            origin: Origin::File {
                origin: "rig.toml".into(),
                line: 3,
                column: 1,
            },
        }
    }

    fn wav_i16(frames: &[[i16; 2]], rate: u32) -> Vec<u8> {
        let spec = hound::WavSpec {
            channels: 2,
            sample_rate: rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut buf = Cursor::new(Vec::new());
        let mut w = hound::WavWriter::new(&mut buf, spec).unwrap();
        for f in frames {
            w.write_sample(f[0]).unwrap();
            w.write_sample(f[1]).unwrap();
        }
        w.finalize().unwrap();
        buf.into_inner()
    }

    #[test]
    fn integer_samples_scale_by_full_scale_then_scale_and_offset() {
        let bytes = wav_i16(&[[16384, -32768], [0, 8192], [-16384, 32767]], 1000);
        let chans = [
            channel("a", 1, Some(9.81), 1.0, 0.0),
            channel("b", 0, Some(2.0), 10.0, 1.0),
        ];
        let mut d = WavDecoder::new(Cursor::new(bytes), &chans, "wav").unwrap();
        assert_eq!(d.rate_hz(), 1000.0);
        let b = d.next_block(0, 10, 5_000, 0).unwrap().unwrap();
        assert_eq!(b.rows(), 3);
        assert_eq!(b.t_source_ns, vec![5_000, 1_005_000, 2_005_000]);
        // a = wav channel 1 * 9.81; b = wav channel 0 * 2 * 10 + 1.
        assert_eq!(b.row(0, 2).unwrap(), &[-9.81, 0.5 * 20.0 + 1.0]);
        assert_eq!(b.row(1, 2).unwrap(), &[0.25 * 9.81, 1.0]);
        assert!((b.row(2, 2).unwrap()[0] - 9.81 * 32767.0 / 32768.0).abs() < 1e-12);
        assert!(d.next_block(0, 10, 0, 0).unwrap().is_none());
    }

    #[test]
    fn float_samples_and_blocks_continue() {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: 48000,
            bits_per_sample: 32,
            sample_format: hound::SampleFormat::Float,
        };
        let mut buf = Cursor::new(Vec::new());
        let mut w = hound::WavWriter::new(&mut buf, spec).unwrap();
        for k in 0..100 {
            w.write_sample(k as f32 / 100.0).unwrap();
        }
        w.finalize().unwrap();
        let chans = [channel("v", 0, Some(5.0), 1.0, 0.0)];
        let mut d = WavDecoder::new(Cursor::new(buf.into_inner()), &chans, "wav").unwrap();
        let a = d.next_block(0, 60, 0, 0).unwrap().unwrap();
        let b = d.next_block(0, 60, 0, 0).unwrap().unwrap();
        assert_eq!((a.rows(), b.rows(), b.first_seq), (60, 40, 60));
        assert!((b.values[0] - 0.6 * 5.0).abs() < 1e-6);
    }

    #[test]
    fn bad_mappings_name_the_channel_and_the_rig_position() {
        let bytes = wav_i16(&[[0, 0]], 1000);
        let e = WavDecoder::new(
            Cursor::new(bytes.clone()),
            &[channel("z", 2, Some(1.0), 1.0, 0.0)],
            "wav",
        )
        .err()
        .unwrap();
        assert_eq!(
            e.to_string(),
            "rig.toml:3:1: channel `z` maps wav_channel = 2, but the file has 2 channel(s) (0 to 1)"
        );
        let e = WavDecoder::new(
            Cursor::new(bytes.clone()),
            &[channel("z", 0, None, 1.0, 0.0)],
            "wav",
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("no full_scale"), "{e}");
        let e = WavDecoder::new(
            Cursor::new(b"RIFF....nonsense".to_vec()),
            &[channel("z", 0, Some(1.0), 1.0, 0.0)],
            "wav",
        )
        .err()
        .unwrap();
        assert!(matches!(e, WavError::Riff { .. }), "{e}");
    }
}
