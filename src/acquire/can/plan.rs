//! Where each channel's signal sits: the rig's `[[channel]]` tables and a
//! source's `signals = "all"` / `messages = [...]` resolved against the DBC
//! (or an inline `can` mapping) into [`Placed`] signals, each with the
//! chain of multiplexor conditions (cantools' signal tree, root first) that
//! must hold for it to be in a frame. Pure; used by [`super::decode`], which
//! groups and runs them. Must not read files.

use super::bits::{BitField, BitFieldError};
use super::dbc::{Dbc, Message, Signal, ValueType};
use super::decode::DecoderError;
use super::frame::message_key;
use crate::rig::{CanSignal, Channel, ChannelMapping, DbcSelect, Origin};

/// How the raw bits become a number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ValueKind {
    Unsigned,
    Signed,
    /// IEEE 754 half, single or double precision (by the signal's length).
    Float16,
    Float32,
    Float64,
    /// J1939: the frame id's low byte, not payload bits.
    SourceAddress,
}

/// A signal's bits with the DBC's `raw * factor + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Field {
    pub bits: BitField,
    pub kind: ValueKind,
    pub factor: f64,
    pub offset: f64,
}

/// A multiplexor that must hold one of `ranges` (cantools: the int of its
/// scaled value is one of the child's `multiplexer_ids`).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Condition {
    pub field: Field,
    pub ranges: Vec<(u64, u64)>,
    /// "MUX_A=1" for the group name.
    pub label: String,
}

/// One channel's signal with where it goes.
pub(crate) struct Placed {
    /// Message key (id, bit 31 for extended), or the PGN for J1939.
    pub key: u32,
    /// The message's own key (id, bit 31 for extended), J1939 included:
    /// messages that share a PGN are told apart by it.
    pub exact: u32,
    pub j1939: bool,
    pub conditions: Vec<Condition>,
    /// "Message" (conditions are appended by the grouping).
    pub message_name: String,
    pub field: Field,
    /// DBC `[min|max]`, `None` for no range and inline signals.
    pub range: Option<(f64, f64)>,
    pub description: String,
    /// The unit the DBC gives.
    pub dbc_unit: String,
    /// `VAL_` labels of the signal.
    pub labels: Vec<(i64, String)>,
}

/// J1939 parameter group number of a 29-bit id: data page, PDU format and,
/// for PDU2 (PF >= 240), PDU specific; priority, destination (PDU1) and
/// source address ignored.
pub(crate) fn pgn(id: u32) -> u32 {
    let pf = (id >> 16) & 0xFF;
    let high = (id >> 16) & 0x3FF;
    if pf >= 240 {
        (high << 8) | ((id >> 8) & 0xFF)
    } else {
        high << 8
    }
}

fn bad(ch: &Channel, reason: String) -> DecoderError {
    DecoderError::BadSignal {
        channel: ch.name.clone(),
        origin: ch.origin.to_string(),
        reason,
    }
}

fn bad_bits(ch: &Channel, e: BitFieldError) -> DecoderError {
    bad(ch, e.to_string())
}

pub(crate) fn place_inline(ch: &Channel, s: &CanSignal) -> Result<Placed, DecoderError> {
    let bits = BitField::new(s.start_bit, s.length, s.byte_order).map_err(|e| bad_bits(ch, e))?;
    let id_text = if s.extended {
        format!("0x{:08X}", s.id)
    } else {
        format!("0x{:03X}", s.id)
    };
    let conditions = match s.mux {
        Some(m) => vec![Condition {
            field: Field {
                bits: BitField::new(m.start_bit, m.length, s.byte_order)
                    .map_err(|e| bad_bits(ch, e))?,
                kind: ValueKind::Unsigned,
                factor: 1.0,
                offset: 0.0,
            },
            ranges: vec![(m.value, m.value)],
            label: format!("mux={}", m.value),
        }],
        None => Vec::new(),
    };
    Ok(Placed {
        key: message_key(s.id, s.extended),
        exact: message_key(s.id, s.extended),
        j1939: false,
        conditions,
        message_name: id_text.clone(),
        field: Field {
            bits,
            kind: if s.signed {
                ValueKind::Signed
            } else {
                ValueKind::Unsigned
            },
            factor: 1.0,
            offset: 0.0,
        },
        range: None,
        description: format!("CAN {id_text} bits {}+{}", s.start_bit, s.length),
        dbc_unit: String::new(),
        labels: Vec::new(),
    })
}

/// A DBC signal's bits and value kind.
pub(crate) fn dbc_field(sig: &Signal) -> Result<Field, String> {
    let (Ok(start), Ok(len)) = (u16::try_from(sig.start_bit), u16::try_from(sig.length)) else {
        return Err("start bit or length out of range".to_string());
    };
    let bits = BitField::new(start, len, sig.byte_order).map_err(|e| e.to_string())?;
    let kind = match (sig.value_type, len) {
        (ValueType::Integer, _) if sig.signed => ValueKind::Signed,
        (ValueType::Integer, _) => ValueKind::Unsigned,
        // cantools decodes a float signal by its length (bitstruct f16/32/64).
        (_, 16) => ValueKind::Float16,
        (_, 32) => ValueKind::Float32,
        (_, 64) => ValueKind::Float64,
        (_, n) => return Err(format!("an IEEE float signal of {n} bits")),
    };
    Ok(Field {
        bits,
        kind,
        factor: sig.factor,
        offset: sig.offset,
    })
}

/// The multiplexor chain of `sig`, root first; `Err` says why it is never
/// in a frame (cantools never decodes it either).
pub(crate) fn conditions(msg: &Message, sig: &Signal) -> Result<Vec<Condition>, String> {
    let mut chain = Vec::new();
    let mut current = sig;
    while let Some(parent_name) = &current.multiplexer {
        if chain.len() > msg.signals.len() {
            return Err(format!("its multiplexors in {} form a cycle", msg.name));
        }
        let Some(parent) = msg.signal(parent_name) else {
            return Err(format!(
                "its multiplexor {parent_name} is not a signal of {}",
                msg.name
            ));
        };
        if !parent.mux.is_multiplexor() {
            return Err(format!(
                "its multiplexor {parent_name} is not marked M or mNM in {}",
                msg.name
            ));
        }
        if current.multiplexer_ids.is_empty() {
            return Err(format!("no value of {parent_name} selects it"));
        }
        let field = dbc_field(parent).map_err(|e| format!("multiplexor {parent_name}: {e}"))?;
        chain.push(Condition {
            field,
            ranges: current.multiplexer_ids.clone(),
            label: format!("{parent_name}={}", ranges_text(&current.multiplexer_ids)),
        });
        current = parent;
    }
    chain.reverse();
    Ok(chain)
}

fn ranges_text(ranges: &[(u64, u64)]) -> String {
    let parts: Vec<String> = ranges
        .iter()
        .map(|&(lo, hi)| {
            if lo == hi {
                lo.to_string()
            } else {
                format!("{lo}-{hi}")
            }
        })
        .collect();
    parts.join(",")
}

/// A DBC signal placed; `Err` is the reason it cannot be decoded.
pub(crate) fn place_signal(dbc: &Dbc, msg: &Message, sig: &Signal) -> Result<Placed, String> {
    let field = dbc_field(sig)?;
    let conditions = conditions(msg, sig)?;
    let j1939 = dbc.is_j1939(msg);
    let range = match (sig.min, sig.max) {
        // A DBC writes min and max rounded to a few digits; a value that is
        // exactly max may compute a few ulps above it.
        (Some(lo), Some(hi)) => {
            let tol = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
            Some((lo - tol, hi + tol))
        }
        _ => None,
    };
    Ok(Placed {
        key: if j1939 {
            pgn(msg.id)
        } else {
            message_key(msg.id, msg.extended)
        },
        exact: message_key(msg.id, msg.extended),
        j1939,
        conditions,
        message_name: msg.name.clone(),
        field,
        range,
        description: format!("DBC {}.{} [{}]", msg.name, sig.name, sig.unit),
        dbc_unit: sig.unit.clone(),
        labels: sig.choices.clone(),
    })
}

/// The three "Message.Signal" names closest to `name`.
pub(crate) fn nearest_signals(dbc: &Dbc, name: &str) -> Vec<String> {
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

/// The DBC's messages a selection takes, each once, in DBC order; a
/// message two ids share is taken as cantools takes it (the last).
pub(crate) fn selected_messages<'d>(
    dbc: &'d Dbc,
    select: &DbcSelect,
    source_name: &str,
) -> Result<Vec<&'d Message>, DecoderError> {
    // The key a frame is matched by: the PGN for J1939, else the id.
    // The key a message is told apart by: its id (J1939 messages that
    // share a PGN are all kept; a frame takes the one with its exact id).
    let key = |m: &Message| (u8::from(m.extended), m.id);
    let last_of_key = |m: &Message| {
        !dbc.messages
            .iter()
            .rev()
            .take_while(|o| !std::ptr::eq(*o, m))
            .any(|o| key(o) == key(m))
    };
    match select {
        DbcSelect::None => Ok(Vec::new()),
        DbcSelect::All { .. } => Ok(dbc.messages.iter().filter(|m| last_of_key(m)).collect()),
        DbcSelect::Messages { names, origin } => {
            let mut out: Vec<&Message> = Vec::new();
            for name in names {
                let m = find_message(dbc, name)
                    .ok_or_else(|| unknown_message(dbc, name, origin, source_name))?;
                if !out.iter().any(|o| std::ptr::eq(*o, m)) {
                    out.push(m);
                }
            }
            Ok(out)
        }
    }
}

/// By name, else by id (`0x1A0`, or decimal; with or without bit 31).
fn find_message<'d>(dbc: &'d Dbc, name: &str) -> Option<&'d Message> {
    if let Some(m) = dbc.message(name) {
        return Some(m);
    }
    let id = match name.strip_prefix("0x").or_else(|| name.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok()?,
        None => name.parse().ok()?,
    };
    dbc.messages
        .iter()
        .rev()
        .find(|m| m.dbc_id == id || u64::from(m.id) == id)
}

fn unknown_message(dbc: &Dbc, name: &str, origin: &Origin, source_name: &str) -> DecoderError {
    let mut all: Vec<(f64, &str)> = dbc
        .messages
        .iter()
        .map(|m| (strsim::jaro_winkler(name, &m.name), m.name.as_str()))
        .collect();
    all.sort_by(|a, b| b.0.total_cmp(&a.0));
    DecoderError::UnknownMessage {
        origin: origin.to_string(),
        source_name: source_name.to_string(),
        message: name.to_string(),
        nearest: all
            .into_iter()
            .take(3)
            .map(|(_, n)| n.to_string())
            .collect(),
    }
}

/// One channel per signal of the selected messages (`Message.Signal`,
/// quantity `signal`, unit from the DBC) that no explicit channel maps.
pub(crate) fn expand(
    dbc: &Dbc,
    select: &DbcSelect,
    explicit: &[Channel],
    source_name: &str,
) -> Result<Vec<Channel>, DecoderError> {
    let origin = match select {
        DbcSelect::None => return Ok(Vec::new()),
        DbcSelect::All { origin } | DbcSelect::Messages { origin, .. } => origin,
    };
    let mapped = |full: &str| {
        explicit
            .iter()
            .any(|c| c.mapping.dbc_signal.as_deref() == Some(full) || c.name == full)
    };
    let mut out: Vec<Channel> = Vec::new();
    for m in selected_messages(dbc, select, source_name)? {
        for s in &m.signals {
            let full = format!("{}.{}", m.name, s.name);
            if mapped(&full) || out.iter().any(|c| c.name == full) {
                continue;
            }
            out.push(Channel {
                name: full.clone(),
                quantity: "signal".to_string(),
                unit: s.unit.clone(),
                scale: 1.0,
                offset: 0.0,
                harvester: 0,
                description: String::new(),
                source: Some(source_name.to_string()),
                noise_rms: 0.0,
                resolution: 0.0,
                mapping: ChannelMapping {
                    dbc_signal: Some(full),
                    ..ChannelMapping::default()
                },
                origin: origin.clone(),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pgn_ignores_priority_source_and_pdu1_destination() {
        // PDU2 (PF 0xFE >= 240): PS is part of the PGN.
        assert_eq!(pgn(0x18FE_F100), 0xFEF1);
        assert_eq!(pgn(0x0CFE_F1FE), 0xFEF1);
        // PDU1 (PF 0xEF < 240): PS is a destination address.
        assert_eq!(pgn(0x18EF_2100), 0xEF00);
        assert_eq!(pgn(0x18EF_FF00), 0xEF00);
        // Data page.
        assert_eq!(pgn(0x19FE_F100), 0x1_FEF1);
    }
}
