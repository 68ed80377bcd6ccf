//! Frames to sample rows: the [`CanDecoder`] built once from the rig's
//! channels (and a DBC text when given), then fed frames one at a time.
//!
//! Owns the start-up checks (every `dbc_signal` names a real message and
//! signal; every inline `can` signal fits a payload), the grouping (one
//! [`ChannelGroup`] per CAN message, and per multiplexor value for
//! multiplexed signals), and the per-frame arithmetic:
//! `physical = raw * factor + offset` (DBC `SG_`), then the rig channel's
//! `value = physical * scale + offset` on top. Decoding allocates nothing.
//! It must not read files, sockets or clocks.

use std::collections::BTreeMap;

use can_dbc::{Dbc, MessageId, MultiplexIndicator, NumericValue, SignalExtendedValueType};

use super::bits::{BitField, BitFieldError, window};
use super::frame::{CanFrame, message_key};
use crate::recording::{ChannelGroup, ChannelInfo};
use crate::rig::{ByteOrder, CanSignal, Channel};

/// Distinct unknown ids counted one by one; beyond this only the total.
pub const MAX_TRACKED_UNKNOWN_IDS: usize = 256;

/// Why a decoder cannot be built from the rig's channels.
#[derive(Debug, thiserror::Error)]
pub enum DecoderError {
    #[error("the DBC file does not parse: {reason}")]
    Dbc { reason: String },
    #[error(
        "channel '{channel}' ({origin}): dbc_signal = \"{signal}\" is not in the DBC{}",
        hint(nearest)
    )]
    UnknownSignal {
        channel: String,
        origin: String,
        signal: String,
        nearest: Vec<String>,
    },
    #[error("channel '{channel}' ({origin}): dbc_signal = \"{signal}\" must be \"Message.Signal\"")]
    BadSignalName {
        channel: String,
        origin: String,
        signal: String,
    },
    #[error(
        "channel '{channel}' ({origin}): dbc_signal = \"{signal}\" needs a DBC file (`dbc` in the source) or an inline `can` mapping"
    )]
    NoDbc {
        channel: String,
        origin: String,
        signal: String,
    },
    #[error("channel '{channel}' ({origin}): {reason}")]
    BadSignal {
        channel: String,
        origin: String,
        reason: String,
    },
    #[error(
        "channel '{channel}' ({origin}) is read from source '{source_name}' but has no `dbc_signal` or `can` mapping"
    )]
    NoMapping {
        channel: String,
        origin: String,
        source_name: String,
    },
}

fn hint(nearest: &[String]) -> String {
    if nearest.is_empty() {
        String::new()
    } else {
        format!("; nearest: {}", nearest.join(", "))
    }
}

/// How the raw bits become a number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ValueKind {
    Unsigned,
    Signed,
    /// DBC `SIG_VALTYPE_ ... : 1`.
    Float32,
    /// DBC `SIG_VALTYPE_ ... : 2`.
    Float64,
}

/// One channel's signal with its whole calibration.
#[derive(Clone, Debug)]
struct SignalPlan {
    field: BitField,
    kind: ValueKind,
    factor: f64,
    offset: f64,
    /// DBC `[min|max]`; `None` for `[0|0]` (no range) and inline signals.
    range: Option<(f64, f64)>,
    scale: f64,
    channel_offset: f64,
}

impl SignalPlan {
    #[inline]
    fn physical(&self, w: &[u8; super::bits::WINDOW]) -> f64 {
        match self.kind {
            ValueKind::Unsigned => self.field.raw(w) as f64 * self.factor + self.offset,
            ValueKind::Signed => self.field.signed(w) as f64 * self.factor + self.offset,
            ValueKind::Float32 => {
                f64::from(f32::from_bits(self.field.raw(w) as u32)) * self.factor + self.offset
            }
            ValueKind::Float64 => f64::from_bits(self.field.raw(w)) * self.factor + self.offset,
        }
    }
}

/// Which frames of a message a group takes: all, or those whose
/// multiplexor field holds `value`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Selector {
    field: BitField,
    value: u64,
}

#[derive(Clone, Debug)]
struct GroupPlan {
    key: u32,
    selector: Option<Selector>,
    info: ChannelGroup,
    signals: Vec<SignalPlan>,
    /// Payload bytes every signal (and the selector) needs.
    bytes_needed: usize,
    out_of_range: Vec<u64>,
    row: Vec<f64>,
}

/// What one frame was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameOutcome {
    /// A data frame of a mapped message: `rows` rows were emitted (0 when
    /// its multiplexor value has no mapped channels).
    Decoded {
        rows: u8,
    },
    /// A mapped message, but shorter than its signals need.
    TooShort,
    /// A data frame whose id no channel maps.
    UnknownId,
    Remote,
    Error,
}

/// Counters over all frames decoded so far.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct DecodeStats {
    pub frames: u64,
    /// Frames that produced at least one row.
    pub decoded: u64,
    pub rows: u64,
    pub unknown_id_frames: u64,
    /// Per unknown id (key: id, bit 31 set for extended), at most
    /// [`MAX_TRACKED_UNKNOWN_IDS`] ids.
    pub unknown_ids: BTreeMap<u32, u64>,
    pub too_short: u64,
    /// Frames of a multiplexed message whose multiplexor value no group takes.
    pub unmapped_mux: u64,
    pub remote_frames: u64,
    pub error_frames: u64,
    pub bus_off: u64,
}

/// Decodes frames into rows of the groups it was built with.
#[derive(Clone, Debug)]
pub struct CanDecoder {
    groups: Vec<GroupPlan>,
    /// Sorted by message key: (key, index of the first group, count).
    messages: Vec<(u32, usize, usize)>,
    stats: DecodeStats,
}

impl CanDecoder {
    /// Builds the decoder for source `source_name` from the rig's channels
    /// that belong to it (no `source`, or `source = source_name`) and have
    /// a CAN mapping, with the DBC text if the source names one.
    pub fn new(
        source_name: &str,
        channels: &[Channel],
        dbc_text: Option<&str>,
    ) -> Result<CanDecoder, DecoderError> {
        let dbc = match dbc_text {
            Some(text) => Some(Dbc::try_from(text).map_err(|e| DecoderError::Dbc {
                reason: e.to_string(),
            })?),
            None => None,
        };
        let mut groups: Vec<GroupPlan> = Vec::new();
        for ch in channels {
            if ch.source.as_deref().is_some_and(|s| s != source_name) {
                continue;
            }
            let Some(placed) = place_channel(ch, dbc.as_ref(), source_name)? else {
                continue;
            };
            add_to_group(&mut groups, ch, placed);
        }
        groups.sort_by_key(|g| g.key);
        let mut messages: Vec<(u32, usize, usize)> = Vec::new();
        for (i, g) in groups.iter().enumerate() {
            match messages.last_mut() {
                Some((key, _, count)) if *key == g.key => *count += 1,
                _ => messages.push((g.key, i, 1)),
            }
        }
        Ok(CanDecoder {
            groups,
            messages,
            stats: DecodeStats::default(),
        })
    }

    /// The channel groups, in the order of the `group` indices `decode`
    /// emits (0-based; the caller adds its first recording group index).
    pub fn groups(&self) -> Vec<ChannelGroup> {
        self.groups.iter().map(|g| g.info.clone()).collect()
    }

    pub fn group_count(&self) -> usize {
        self.groups.len()
    }

    pub fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    /// Values outside the DBC `[min|max]` per channel so far (still
    /// recorded): (group, channel name, count), only non-zero counts.
    pub fn out_of_range(&self) -> Vec<(usize, String, u64)> {
        let mut out = Vec::new();
        for (gi, g) in self.groups.iter().enumerate() {
            for (ci, &n) in g.out_of_range.iter().enumerate() {
                if n > 0 {
                    out.push((gi, g.info.channels[ci].name.clone(), n));
                }
            }
        }
        out
    }

    /// Decodes one frame: calls `emit(group, t_ns, row)` once per group
    /// that takes it (a plain group and a multiplexed one may both do).
    #[inline]
    pub fn decode(
        &mut self,
        frame: &CanFrame,
        mut emit: impl FnMut(usize, i64, &[f64]),
    ) -> FrameOutcome {
        self.stats.frames += 1;
        if frame.error {
            self.stats.error_frames += 1;
            self.stats.bus_off += u64::from(frame.is_bus_off());
            return FrameOutcome::Error;
        }
        if frame.remote {
            self.stats.remote_frames += 1;
            return FrameOutcome::Remote;
        }
        let key = frame.key();
        let Ok(m) = self.messages.binary_search_by_key(&key, |m| m.0) else {
            self.count_unknown(key);
            return FrameOutcome::UnknownId;
        };
        let (_, first, count) = self.messages[m];
        let w = window(frame.payload());
        let len = frame.payload().len();
        let mut rows = 0u8;
        let mut short = false;
        for (gi, g) in self.groups[first..first + count].iter_mut().enumerate() {
            if let Some(sel) = g.selector
                && (sel.field.bytes_needed() > len || sel.field.raw(&w) != sel.value)
            {
                continue;
            }
            if g.bytes_needed > len {
                short = true;
                continue;
            }
            for (i, s) in g.signals.iter().enumerate() {
                let physical = s.physical(&w);
                if let Some((lo, hi)) = s.range
                    && !(lo..=hi).contains(&physical)
                {
                    g.out_of_range[i] += 1;
                }
                g.row[i] = physical * s.scale + s.channel_offset;
            }
            emit(first + gi, frame.t_ns, &g.row);
            rows += 1;
        }
        self.finish_frame(rows, short)
    }

    fn finish_frame(&mut self, rows: u8, short: bool) -> FrameOutcome {
        if rows > 0 {
            self.stats.decoded += 1;
            self.stats.rows += u64::from(rows);
            FrameOutcome::Decoded { rows }
        } else if short {
            self.stats.too_short += 1;
            FrameOutcome::TooShort
        } else {
            self.stats.unmapped_mux += 1;
            FrameOutcome::Decoded { rows: 0 }
        }
    }

    fn count_unknown(&mut self, key: u32) {
        self.stats.unknown_id_frames += 1;
        let tracked = self.stats.unknown_ids.len();
        if let Some(n) = self.stats.unknown_ids.get_mut(&key) {
            *n += 1;
        } else if tracked < MAX_TRACKED_UNKNOWN_IDS {
            self.stats.unknown_ids.insert(key, 1);
        }
    }
}

/// A channel's signal with where it goes.
struct Placed {
    key: u32,
    selector: Option<Selector>,
    group_name: String,
    signal: SignalPlan,
    description: String,
}

/// Resolves one channel's mapping; `None` for channels with no CAN mapping
/// that are not tied to this source.
fn place_channel(
    ch: &Channel,
    dbc: Option<&Dbc>,
    source_name: &str,
) -> Result<Option<Placed>, DecoderError> {
    let origin = ch.origin.to_string();
    match (&ch.mapping.dbc_signal, dbc, &ch.mapping.can) {
        (Some(signal), Some(dbc), _) => place_dbc(ch, dbc, signal, source_name).map(Some),
        (_, _, Some(inline)) => place_inline(ch, inline, source_name).map(Some),
        (Some(signal), None, None) => Err(DecoderError::NoDbc {
            channel: ch.name.clone(),
            origin,
            signal: signal.clone(),
        }),
        (None, _, None) if ch.source.as_deref() == Some(source_name) => {
            Err(DecoderError::NoMapping {
                channel: ch.name.clone(),
                origin,
                source_name: source_name.to_string(),
            })
        }
        (None, _, None) => Ok(None),
    }
}

fn bad_signal(ch: &Channel, e: BitFieldError) -> DecoderError {
    DecoderError::BadSignal {
        channel: ch.name.clone(),
        origin: ch.origin.to_string(),
        reason: e.to_string(),
    }
}

fn place_inline(ch: &Channel, s: &CanSignal, source_name: &str) -> Result<Placed, DecoderError> {
    let field =
        BitField::new(s.start_bit, s.length, s.byte_order).map_err(|e| bad_signal(ch, e))?;
    let selector = match s.mux {
        Some(m) => Some(Selector {
            field: BitField::new(m.start_bit, m.length, s.byte_order)
                .map_err(|e| bad_signal(ch, e))?,
            value: m.value,
        }),
        None => None,
    };
    let id_text = if s.extended {
        format!("0x{:08X}", s.id)
    } else {
        format!("0x{:03X}", s.id)
    };
    let group_name = match s.mux {
        Some(m) => format!("{source_name}/{id_text}/mux={}", m.value),
        None => format!("{source_name}/{id_text}"),
    };
    Ok(Placed {
        key: message_key(s.id, s.extended),
        selector,
        group_name,
        signal: SignalPlan {
            field,
            kind: if s.signed {
                ValueKind::Signed
            } else {
                ValueKind::Unsigned
            },
            factor: 1.0,
            offset: 0.0,
            range: None,
            scale: ch.scale,
            channel_offset: ch.offset,
        },
        description: format!("CAN {id_text} bits {}+{}", s.start_bit, s.length),
    })
}

fn place_dbc(
    ch: &Channel,
    dbc: &Dbc,
    name: &str,
    source_name: &str,
) -> Result<Placed, DecoderError> {
    let origin = ch.origin.to_string();
    let Some((msg_name, sig_name)) = name.split_once('.') else {
        return Err(DecoderError::BadSignalName {
            channel: ch.name.clone(),
            origin,
            signal: name.to_string(),
        });
    };
    let found = dbc
        .messages
        .iter()
        .find(|m| m.name == msg_name)
        .and_then(|m| Some((m, m.signals.iter().find(|s| s.name == sig_name)?)));
    let Some((msg, sig)) = found else {
        return Err(DecoderError::UnknownSignal {
            channel: ch.name.clone(),
            origin,
            signal: name.to_string(),
            nearest: nearest_signals(dbc, name),
        });
    };
    let bad = |reason: String| DecoderError::BadSignal {
        channel: ch.name.clone(),
        origin: ch.origin.to_string(),
        reason,
    };
    let (start, len) = (u16::try_from(sig.start_bit), u16::try_from(sig.size));
    let (Ok(start), Ok(len)) = (start, len) else {
        return Err(bad(format!("{name}: start bit or size out of range")));
    };
    let order = match sig.byte_order {
        can_dbc::ByteOrder::LittleEndian => ByteOrder::LittleEndian,
        can_dbc::ByteOrder::BigEndian => ByteOrder::BigEndian,
    };
    let field = BitField::new(start, len, order).map_err(|e| bad(format!("{name}: {e}")))?;
    let kind = match dbc.extended_value_type_for_signal(msg.id, &sig.name) {
        Some(SignalExtendedValueType::IEEEfloat32Bit) if len == 32 => ValueKind::Float32,
        Some(SignalExtendedValueType::IEEEdouble64bit) if len == 64 => ValueKind::Float64,
        Some(
            SignalExtendedValueType::IEEEfloat32Bit | SignalExtendedValueType::IEEEdouble64bit,
        ) => {
            return Err(bad(format!("{name}: a float signal of {len} bits")));
        }
        _ if sig.value_type == can_dbc::ValueType::Signed => ValueKind::Signed,
        _ => ValueKind::Unsigned,
    };
    let (key, mut group_name) = match msg.id {
        MessageId::Standard(id) => (message_key(u32::from(id), false), msg.name.clone()),
        MessageId::Extended(id) => (message_key(id, true), msg.name.clone()),
    };
    let selector = match sig.multiplexer_indicator {
        MultiplexIndicator::MultiplexedSignal(k)
        | MultiplexIndicator::MultiplexorAndMultiplexedSignal(k) => {
            let Some(mux) = msg
                .signals
                .iter()
                .find(|s| s.multiplexer_indicator == MultiplexIndicator::Multiplexor)
            else {
                return Err(bad(format!(
                    "{name} is multiplexed (m{k}) but {msg_name} has no multiplexor (M)"
                )));
            };
            let mux_order = match mux.byte_order {
                can_dbc::ByteOrder::LittleEndian => ByteOrder::LittleEndian,
                can_dbc::ByteOrder::BigEndian => ByteOrder::BigEndian,
            };
            let mux_field = BitField::new(mux.start_bit as u16, mux.size as u16, mux_order)
                .map_err(|e| bad(format!("{msg_name}.{}: {e}", mux.name)))?;
            group_name = format!("{group_name}/{}={k}", mux.name);
            Some(Selector {
                field: mux_field,
                value: k,
            })
        }
        _ => None,
    };
    let (lo, hi) = (numeric(sig.min), numeric(sig.max));
    Ok(Placed {
        key,
        selector,
        group_name: format!("{source_name}/{group_name}"),
        signal: SignalPlan {
            field,
            kind,
            factor: sig.factor,
            offset: sig.offset,
            // A DBC writes min and max rounded to a few digits; a value
            // that is exactly max may compute a few ulps above it.
            range: (lo != 0.0 || hi != 0.0).then(|| {
                let tol = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
                (lo - tol, hi + tol)
            }),
            scale: ch.scale,
            channel_offset: ch.offset,
        },
        description: format!("DBC {name} [{}]", sig.unit),
    })
}

fn numeric(v: NumericValue) -> f64 {
    match v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

/// The three "Message.Signal" names closest to `name`.
fn nearest_signals(dbc: &Dbc, name: &str) -> Vec<String> {
    let mut all: Vec<(f64, String)> = dbc
        .messages
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(move |s| format!("{}.{}", m.name, s.name))
        })
        .map(|full| (strsim::jaro_winkler(name, &full), full))
        .collect();
    all.sort_by(|a, b| b.0.total_cmp(&a.0));
    all.into_iter().take(3).map(|(_, s)| s).collect()
}

fn add_to_group(groups: &mut Vec<GroupPlan>, ch: &Channel, p: Placed) {
    let info = ChannelInfo {
        name: ch.name.clone(),
        quantity: ch.quantity.clone(),
        unit: ch.unit.clone(),
        scale: ch.scale,
        offset: ch.offset,
        description: if ch.description.is_empty() {
            p.description
        } else {
            ch.description.clone()
        },
    };
    let needed = p
        .signal
        .field
        .bytes_needed()
        .max(p.selector.map_or(0, |s| s.field.bytes_needed()));
    let existing = groups
        .iter_mut()
        .find(|g| g.key == p.key && g.selector == p.selector);
    let g = match existing {
        Some(g) => g,
        None => {
            groups.push(GroupPlan {
                key: p.key,
                selector: p.selector,
                info: ChannelGroup {
                    name: p.group_name,
                    channels: Vec::new(),
                },
                signals: Vec::new(),
                bytes_needed: 0,
                out_of_range: Vec::new(),
                row: Vec::new(),
            });
            groups.last_mut().expect("just pushed")
        }
    };
    g.info.channels.push(info);
    g.signals.push(p.signal);
    g.bytes_needed = g.bytes_needed.max(needed);
    g.out_of_range.push(0);
    g.row.push(0.0);
}

#[cfg(test)]
#[path = "decode_tests.rs"]
pub(crate) mod tests;
