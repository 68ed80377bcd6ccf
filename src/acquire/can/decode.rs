//! Frames to sample rows: the [`CanDecoder`] built once from the rig's
//! channels (and a parsed [`Dbc`] when given), then fed frames one at a
//! time.
//!
//! Owns the start-up checks (every `dbc_signal` names a real message and
//! signal; every inline `can` signal fits a payload), the grouping (one
//! [`ChannelGroup`] per CAN message and chain of multiplexor conditions,
//! as cantools' signal tree: extended multiplexing, multiplexed
//! multiplexors, several multiplexors in one message), J1939 matching by
//! PGN, and the per-frame arithmetic: `physical = raw * factor + offset`
//! (DBC `SG_`), then the rig channel's `value = physical * scale + offset`
//! on top. A signal that runs past a frame's bytes is NaN in that row and
//! counted; the other signals of the frame are still decoded. Decoding
//! allocates nothing (but for the first count of a broken signal). It must
//! not read files, sockets or clocks.

use std::collections::BTreeMap;

use super::bits::{WINDOW, window};
pub use super::dbc::Dbc;
use super::frame::{CanFrame, message_key};
use super::plan::{self, Condition, Field, Placed, ValueKind};
use crate::recording::{ChannelGroup, ChannelInfo};
use crate::rig::{Channel, DbcSelect};

/// Distinct unknown ids counted one by one; beyond this only the total.
pub const MAX_TRACKED_UNKNOWN_IDS: usize = 256;

/// Why a decoder cannot be built from the rig's channels.
#[derive(Debug, thiserror::Error)]
pub enum DecoderError {
    #[error(transparent)]
    Dbc(#[from] super::dbc::DbcError),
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
    #[error(
        "source '{source_name}' ({origin}): messages: \"{message}\" is neither a message name nor an id in the DBC{}",
        hint(nearest)
    )]
    UnknownMessage {
        origin: String,
        source_name: String,
        message: String,
        nearest: Vec<String>,
    },
    #[error(
        "source '{source_name}' ({origin}): `signals`/`messages` take channels from a DBC, but the source has no `dbc`"
    )]
    SelectWithoutDbc { origin: String, source_name: String },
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

/// One channel's signal with its whole calibration.
#[derive(Clone, Debug)]
struct SignalPlan {
    field: Field,
    /// DBC `[min|max]`; `None` for `[0|0]` (no range) and inline signals.
    range: Option<(f64, f64)>,
    scale: f64,
    channel_offset: f64,
}

fn f16_to_f64(bits: u16) -> f64 {
    let sign = if bits & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((bits >> 10) & 0x1F);
    let frac = f64::from(bits & 0x3FF);
    match exp {
        0 => sign * frac * 2f64.powi(-24),
        31 if frac == 0.0 => sign * f64::INFINITY,
        31 => f64::NAN,
        _ => sign * (1.0 + frac / 1024.0) * 2f64.powi(exp - 15),
    }
}

impl Field {
    /// `raw * factor + offset`; `id` is the frame's id (J1939 source address).
    #[inline]
    fn physical(&self, w: &[u8; WINDOW], id: u32) -> f64 {
        let raw = match self.kind {
            ValueKind::Unsigned => self.bits.raw(w) as f64,
            ValueKind::Signed => self.bits.signed(w) as f64,
            ValueKind::Float16 => f16_to_f64(self.bits.raw(w) as u16),
            ValueKind::Float32 => f64::from(f32::from_bits(self.bits.raw(w) as u32)),
            ValueKind::Float64 => f64::from_bits(self.bits.raw(w)),
            ValueKind::SourceAddress => return f64::from(id & 0xFF),
        };
        raw * self.factor + self.offset
    }

    #[inline]
    fn fits(&self, len: usize) -> bool {
        self.kind == ValueKind::SourceAddress || self.bits.bytes_needed() <= len
    }
}

impl Condition {
    /// cantools: `int(scaled value)` is one of the ids. A multiplexor that
    /// is not in the frame selects nothing.
    #[inline]
    fn holds(&self, w: &[u8; WINDOW], len: usize, id: u32) -> bool {
        if !self.field.fits(len) {
            return false;
        }
        let v = self.field.physical(w, id).trunc();
        if !(0.0..u64::MAX as f64).contains(&v) {
            return false;
        }
        let v = v as u64;
        self.ranges.iter().any(|&(lo, hi)| (lo..=hi).contains(&v))
    }
}

#[derive(Clone, Debug)]
struct GroupPlan {
    /// Sort key: J1939 groups (by PGN) after the others (by message key).
    key: u64,
    /// The DBC message's own key (id and extended flag): among J1939
    /// messages sharing a PGN, a frame with exactly this id takes only
    /// this message, as cantools' lookup by id does.
    exact: u32,
    conditions: Vec<Condition>,
    info: ChannelGroup,
    signals: Vec<SignalPlan>,
    out_of_range: Vec<u64>,
    broken: Vec<u64>,
    row: Vec<f64>,
}

/// What one frame was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameOutcome {
    /// A data frame of a mapped message: `rows` rows were emitted (0 when
    /// its multiplexor values select no mapped channels).
    Decoded {
        rows: u8,
    },
    /// A mapped message, but too short for any of its selected signals.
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
    /// Frames of a mapped message too short for every signal selected.
    pub too_short: u64,
    /// Frames of a multiplexed message whose multiplexor values no group takes.
    pub unmapped_mux: u64,
    /// Per channel: frames in which its signal ran past the frame's bytes
    /// (the value is NaN in that row; the frame's other signals decoded).
    pub broken_signals: BTreeMap<String, u64>,
    pub remote_frames: u64,
    pub error_frames: u64,
    pub bus_off: u64,
    /// Extended frames whose id fits 11 bits, taken by the standard
    /// message of that id because no extended one has it (logs that write
    /// every id with 8 hex digits; cantools ignores the flag too).
    pub extended_as_standard: u64,
}

/// Decodes frames into rows of the groups it was built with.
#[derive(Clone, Debug)]
pub struct CanDecoder {
    groups: Vec<GroupPlan>,
    /// Sorted by group key: (key, index of the first group, count).
    messages: Vec<(u64, usize, usize)>,
    /// Per entry of `messages`: the message a frame without an exact id
    /// match takes (J1939 by PGN: the DBC's last message of that PGN, as a
    /// lookup by PGN keeps the last; else the first group's).
    fallback: Vec<u32>,
    has_j1939: bool,
    /// DBC signals `signals`/`messages` selected that cannot be decoded:
    /// (Message.Signal, why).
    skipped: Vec<(String, String)>,
    stats: DecodeStats,
}

const J1939_FLAG: u64 = 1 << 32;

impl CanDecoder {
    /// Builds the decoder for source `source_name` from the rig's channels
    /// that belong to it (no `source`, or `source = source_name`) and have
    /// a CAN mapping, plus one channel per DBC signal that `select` takes
    /// (`signals = "all"` / `messages = [...]`; explicit channels win), with
    /// the source's DBC if it names one.
    pub fn with_dbc(
        source_name: &str,
        channels: &[Channel],
        dbc: Option<&Dbc>,
        select: &DbcSelect,
    ) -> Result<CanDecoder, DecoderError> {
        let mut skipped = Vec::new();
        let mut all: Vec<Channel> = channels.to_vec();
        match (dbc, select) {
            (_, DbcSelect::None) => {}
            (Some(dbc), _) => {
                for ch in plan::expand(dbc, select, channels, source_name)? {
                    let (msg, sig) = split(ch.mapping.dbc_signal.as_deref().unwrap_or(""));
                    let found = dbc.message(msg).and_then(|m| Some((m, m.signal(sig)?)));
                    match found.map(|(m, s)| plan::place_signal(dbc, m, s)) {
                        Some(Err(reason)) => skipped.push((ch.name.clone(), reason)),
                        _ => all.push(ch),
                    }
                }
            }
            (None, DbcSelect::All { origin } | DbcSelect::Messages { origin, .. }) => {
                return Err(DecoderError::SelectWithoutDbc {
                    origin: origin.to_string(),
                    source_name: source_name.to_string(),
                });
            }
        }
        let mut groups: Vec<GroupPlan> = Vec::new();
        for ch in &all {
            if ch.source.as_deref().is_some_and(|s| s != source_name) {
                continue;
            }
            let Some(placed) = place_channel(ch, dbc, source_name)? else {
                continue;
            };
            add_to_group(&mut groups, ch, placed, source_name);
        }
        if let Some(dbc) = dbc {
            add_source_addresses(&mut groups, dbc, source_name);
        }
        groups.sort_by_key(|g| g.key);
        let mut messages: Vec<(u64, usize, usize)> = Vec::new();
        for (i, g) in groups.iter().enumerate() {
            match messages.last_mut() {
                Some((key, _, count)) if *key == g.key => *count += 1,
                _ => messages.push((g.key, i, 1)),
            }
        }
        let fallback = messages
            .iter()
            .map(|&(key, first, count)| {
                let range = &groups[first..first + count];
                let last_of_pgn = dbc.and_then(|dbc| {
                    dbc.messages
                        .iter()
                        .rev()
                        .filter(|m| {
                            dbc.is_j1939(m) && u64::from(plan::pgn(m.id)) | J1939_FLAG == key
                        })
                        .map(|m| message_key(m.id, m.extended))
                        .find(|k| range.iter().any(|g| g.exact == *k))
                });
                last_of_pgn.unwrap_or(range[0].exact)
            })
            .collect();
        Ok(CanDecoder {
            has_j1939: groups.iter().any(|g| g.key & J1939_FLAG != 0),
            groups,
            messages,
            fallback,
            skipped,
            stats: DecodeStats::default(),
        })
    }

    /// [`CanDecoder::with_dbc`] with a DBC text (errors call it "DBC"; read
    /// the file with [`Dbc::parse`] to have them name it) and no selection.
    pub fn new(
        source_name: &str,
        channels: &[Channel],
        dbc_text: Option<&str>,
    ) -> Result<CanDecoder, DecoderError> {
        let dbc = match dbc_text {
            Some(text) => Some(Dbc::parse(text.as_bytes(), "DBC")?),
            None => None,
        };
        Self::with_dbc(source_name, channels, dbc.as_ref(), &DbcSelect::None)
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

    /// Selected DBC signals left out because they cannot be decoded:
    /// (Message.Signal, why).
    pub fn skipped_signals(&self) -> &[(String, String)] {
        &self.skipped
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
    /// that takes it (a plain group and multiplexed ones may all do).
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
        let search = |k: u64| self.messages.binary_search_by_key(&k, |m| m.0).ok();
        let mut found = search(u64::from(key)).or_else(|| {
            let pgn = J1939_FLAG | u64::from(plan::pgn(frame.id));
            (self.has_j1939 && frame.extended)
                .then(|| search(pgn))
                .flatten()
        });
        if found.is_none() && frame.extended && frame.id <= 0x7FF {
            found = search(u64::from(message_key(frame.id, false)));
            self.stats.extended_as_standard += u64::from(found.is_some());
        }
        let Some(m) = found else {
            self.count_unknown(key);
            return FrameOutcome::UnknownId;
        };
        let (_, first, count) = self.messages[m];
        // One message per frame: the one with the frame's exact id, else
        // (J1939 by PGN, an extended frame taken by a standard message)
        // the first of the messages under this key.
        let chosen = if self.groups[first..first + count]
            .iter()
            .any(|g| g.exact == key)
        {
            key
        } else {
            self.fallback[m]
        };
        let w = window(frame.payload());
        let len = frame.payload().len();
        let mut rows = 0u8;
        let (mut short, mut any_broken) = (false, false);
        for (gi, g) in self.groups[first..first + count].iter_mut().enumerate() {
            if g.exact != chosen {
                continue;
            }
            if !g.conditions.iter().all(|c| c.holds(&w, len, frame.id)) {
                continue;
            }
            let (mut present, mut broken) = (0usize, 0usize);
            for (i, s) in g.signals.iter().enumerate() {
                if !s.field.fits(len) {
                    g.row[i] = f64::NAN;
                    g.broken[i] += 1;
                    broken += 1;
                    continue;
                }
                present += usize::from(s.field.kind != ValueKind::SourceAddress);
                let physical = s.field.physical(&w, frame.id);
                if let Some((lo, hi)) = s.range
                    && !(lo..=hi).contains(&physical)
                {
                    g.out_of_range[i] += 1;
                }
                g.row[i] = physical * s.scale + s.channel_offset;
            }
            any_broken |= broken > 0;
            if present == 0 && broken > 0 {
                short = true;
                continue;
            }
            emit(first + gi, frame.t_ns, &g.row);
            rows += 1;
        }
        if any_broken {
            self.count_broken(first, count, len);
        }
        self.finish_frame(rows, short)
    }

    /// Copies the per-channel counts of the groups with a signal this
    /// frame was too short for into the stats.
    fn count_broken(&mut self, first: usize, count: usize, len: usize) {
        for g in &self.groups[first..first + count] {
            for (i, s) in g.signals.iter().enumerate() {
                if !s.field.fits(len) && g.broken[i] > 0 {
                    let name = &g.info.channels[i].name;
                    match self.stats.broken_signals.get_mut(name) {
                        Some(n) => *n = g.broken[i],
                        None => {
                            self.stats.broken_signals.insert(name.clone(), g.broken[i]);
                        }
                    }
                }
            }
        }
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

fn split(name: &str) -> (&str, &str) {
    name.split_once('.').unwrap_or((name, ""))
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
        (Some(signal), Some(dbc), _) => place_dbc(ch, dbc, signal).map(Some),
        (_, _, Some(inline)) => plan::place_inline(ch, inline).map(Some),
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

fn place_dbc(ch: &Channel, dbc: &Dbc, name: &str) -> Result<Placed, DecoderError> {
    let origin = ch.origin.to_string();
    let Some((msg_name, sig_name)) = name.split_once('.') else {
        return Err(DecoderError::BadSignalName {
            channel: ch.name.clone(),
            origin,
            signal: name.to_string(),
        });
    };
    let found = dbc
        .message(msg_name)
        .and_then(|m| Some((m, m.signal(sig_name)?)));
    let Some((msg, sig)) = found else {
        return Err(DecoderError::UnknownSignal {
            channel: ch.name.clone(),
            origin,
            signal: name.to_string(),
            nearest: plan::nearest_signals(dbc, name),
        });
    };
    plan::place_signal(dbc, msg, sig).map_err(|reason| DecoderError::BadSignal {
        channel: ch.name.clone(),
        origin,
        reason: format!("{name}: {reason}"),
    })
}

/// "source/Message/MUX_A=2/MUX_B=0".
fn group_name(source_name: &str, p: &Placed) -> String {
    let mut name = format!("{source_name}/{}", p.message_name);
    for c in &p.conditions {
        name.push('/');
        name.push_str(&c.label);
    }
    name
}

fn group_key(p: &Placed) -> u64 {
    u64::from(p.key) | if p.j1939 { J1939_FLAG } else { 0 }
}

/// `VAL_` labels keyed by the value as recorded (`raw * factor + offset`,
/// then the channel's scale and offset), as Rust prints that number.
fn recorded_labels(p: &Placed, ch: &Channel) -> Option<BTreeMap<String, String>> {
    if p.labels.is_empty() {
        return None;
    }
    let map = p
        .labels
        .iter()
        .map(|(raw, label)| {
            let v = (*raw as f64 * p.field.factor + p.field.offset) * ch.scale + ch.offset;
            (v.to_string(), label.clone())
        })
        .collect();
    Some(map)
}

fn add_to_group(groups: &mut Vec<GroupPlan>, ch: &Channel, p: Placed, source_name: &str) {
    let info = ChannelInfo {
        name: ch.name.clone(),
        quantity: ch.quantity.clone(),
        unit: if ch.unit.is_empty() {
            p.dbc_unit.clone()
        } else {
            ch.unit.clone()
        },
        scale: ch.scale,
        offset: ch.offset,
        description: if ch.description.is_empty() {
            p.description.clone()
        } else {
            ch.description.clone()
        },
        labels: recorded_labels(&p, ch),
    };
    let key = group_key(&p);
    let g = match groups
        .iter()
        .position(|g| g.key == key && g.exact == p.exact && g.conditions == p.conditions)
    {
        Some(i) => &mut groups[i],
        None => {
            groups.push(GroupPlan {
                key,
                exact: p.exact,
                conditions: p.conditions.clone(),
                info: ChannelGroup {
                    name: group_name(source_name, &p),
                    channels: Vec::new(),
                },
                signals: Vec::new(),
                out_of_range: Vec::new(),
                broken: Vec::new(),
                row: Vec::new(),
            });
            groups.last_mut().expect("just pushed")
        }
    };
    g.info.channels.push(info);
    g.signals.push(SignalPlan {
        field: p.field,
        range: p.range,
        scale: ch.scale,
        channel_offset: ch.offset,
    });
    g.out_of_range.push(0);
    g.broken.push(0);
    g.row.push(0.0);
}

/// J1939: a `<Message>.source_address` channel (quantity `signal`) in the
/// unconditioned group of every J1939 message with mapped signals.
fn add_source_addresses(groups: &mut Vec<GroupPlan>, dbc: &Dbc, source_name: &str) {
    let mut keys: Vec<(u64, u32)> = groups
        .iter()
        .map(|g| (g.key, g.exact))
        .filter(|(k, _)| k & J1939_FLAG != 0)
        .collect();
    keys.sort_unstable();
    keys.dedup();
    for (key, exact) in keys {
        let Some(msg) = dbc
            .messages
            .iter()
            .rev()
            .find(|m| dbc.is_j1939(m) && message_key(m.id, m.extended) == exact)
        else {
            continue;
        };
        let name = format!("{}.source_address", msg.name);
        if groups
            .iter()
            .any(|g| g.info.channels.iter().any(|c| c.name == name))
        {
            continue;
        }
        let sa = Field {
            bits: super::bits::BitField::new(0, 8, crate::rig::ByteOrder::LittleEndian)
                .expect("a valid field"),
            kind: ValueKind::SourceAddress,
            factor: 1.0,
            offset: 0.0,
        };
        let ch = Channel {
            name,
            quantity: "signal".to_string(),
            unit: String::new(),
            scale: 1.0,
            offset: 0.0,
            harvester: 0,
            description: format!("J1939 source address of {}", msg.name),
            source: Some(source_name.to_string()),
            noise_rms: 0.0,
            resolution: 0.0,
            mapping: Default::default(),
            origin: crate::rig::Origin::Override {
                argument: String::new(),
            },
        };
        let placed = Placed {
            key: (key & 0xFFFF_FFFF) as u32,
            exact,
            j1939: true,
            conditions: Vec::new(),
            message_name: msg.name.clone(),
            field: sa,
            range: None,
            description: ch.description.clone(),
            dbc_unit: String::new(),
            labels: Vec::new(),
        };
        add_to_group(groups, &ch, placed, source_name);
    }
}

#[cfg(test)]
#[path = "decode_tests.rs"]
pub(crate) mod tests;
