//! `[[channel]]` tables: what each measured or simulated channel is, its
//! calibration, and how each source kind finds it (a field, a WAV channel,
//! a DBC signal, an inline CAN signal), as typed [`Channel`]s. Part of the
//! schema; reads through `Reader`. Knows the layout only to count its
//! harvesters, and the sources only by name.
//!
//! Inline CAN signals follow the DBC conventions: bit `b` is bit `b % 8`
//! (0 = least significant) of byte `b / 8`; a little-endian (Intel) signal
//! runs up from its start bit, a big-endian (Motorola) one starts at its
//! most significant bit and runs down through each byte, then on to the
//! next byte's bit 7. Every signal must fit a 64-byte CAN FD payload.

use super::RigError;
use super::reader::{MAX_EXACT_INTEGER, Reader, Rule};
use crate::rig::doc::Origin;
use crate::rig::{ByteOrder, CanSignal, Channel, ChannelMapping, Layout, Multiplex, SourceSpec};

pub(super) const CHANNEL: &[&str] = &[
    "name",
    "quantity",
    "unit",
    "scale",
    "offset",
    "harvester",
    "description",
    "source",
    "noise_rms",
    "resolution",
    "field",
    "wav_channel",
    "full_scale",
    "dbc_signal",
    "can",
];
pub(super) const CAN_SIGNAL: &[&str] = &[
    "id",
    "extended",
    "start_bit",
    "length",
    "byte_order",
    "signed",
    "mux_start_bit",
    "mux_length",
    "mux_value",
];
const MUX: [&str; 3] = ["mux_start_bit", "mux_length", "mux_value"];

const SCALE: Rule = Rule::non_zero("a scale factor");
const OFFSET: Rule = Rule::finite("an offset");
const NOISE: Rule = Rule::non_negative("a noise level");
const RESOLUTION: Rule = Rule::non_negative("a resolution");
const FULL_SCALE: Rule = Rule::positive("a full-scale value");

const BYTE_ORDER_NAMES: &[&str] = &["little_endian", "big_endian"];
const BYTE_ORDERS: &[ByteOrder] = &[ByteOrder::LittleEndian, ByteOrder::BigEndian];

/// A CAN FD payload: 64 bytes.
const PAYLOAD_BITS: u64 = 512;
const MAX_STANDARD_ID: u64 = 0x7FF;
const MAX_EXTENDED_ID: u64 = 0x1FFF_FFFF;

/// Every `[[channel]]` in file order. Checks names are unique, harvester
/// indices exist in `layout`, and `source` names one of `sources` (when
/// the rig has any).
pub(super) fn read(
    tables: Vec<Reader<'_>>,
    layout: Option<&Layout>,
    sources: &[SourceSpec],
) -> Result<Vec<Channel>, RigError> {
    let mut channels: Vec<Channel> = Vec::with_capacity(tables.len());
    // (dotted key, origin) of each channel's name, for duplicates.
    let mut named: Vec<(String, Origin)> = Vec::with_capacity(tables.len());
    for mut table in tables {
        let (name, name_origin) = table.required_word("name")?;
        if let Some(index) = channels.iter().position(|c| c.name == name) {
            let (first_key, first_origin) = &named[index];
            return Err(RigError::Duplicate {
                origin: name_origin.clone(),
                key: table.dotted("name"),
                name: name.to_string(),
                first: Box::new((first_key.clone(), first_origin.clone())),
                what: "channel",
            });
        }
        named.push((table.dotted("name"), name_origin.clone()));
        let channel = read_channel(&mut table, name, layout, sources)?;
        table.finish()?;
        channels.push(channel);
    }
    Ok(channels)
}

fn read_channel(
    table: &mut Reader<'_>,
    name: &str,
    layout: Option<&Layout>,
    sources: &[SourceSpec],
) -> Result<Channel, RigError> {
    let origin = table
        .origin()
        .cloned()
        .expect("a channel table has a header");
    let quantity = table.required_word("quantity")?.0.to_string();
    let unit = table.string("unit")?.map(|(u, _)| u.to_string());
    let mut channel = Channel {
        name: name.to_string(),
        quantity,
        unit: unit.clone().unwrap_or_default(),
        scale: table.optional("scale", SCALE, 1.0)?,
        offset: table.optional("offset", OFFSET, 0.0)?,
        harvester: harvester(table, layout)?,
        description: table
            .string("description")?
            .map_or("", |(s, _)| s)
            .to_string(),
        source: source(table, sources)?,
        noise_rms: table.optional("noise_rms", NOISE, 0.0)?,
        resolution: table.optional("resolution", RESOLUTION, 0.0)?,
        mapping: read_mapping(table)?,
        origin,
    };
    // With a `dbc_signal` the DBC's unit is the default (filled in where
    // the DBC is read); otherwise `unit` is required.
    if unit.is_none() {
        if channel.mapping.dbc_signal.is_none() {
            return Err(table.missing("unit", Some("dbc_signal")));
        }
        channel.unit = String::new();
    }
    Ok(channel)
}

/// `harvester`: an index below the layout's number of harvesters (one per
/// strut); a rig without a model has none, and takes only 0.
fn harvester(table: &mut Reader<'_>, layout: Option<&Layout>) -> Result<usize, RigError> {
    let Some((index, origin)) =
        table.integer("harvester", "a harvester index", 0..=MAX_EXACT_INTEGER)?
    else {
        return Ok(0);
    };
    let (layout_name, count) = match layout {
        Some(Layout::QuarterCar { .. }) => ("quarter-car", 1),
        Some(Layout::HalfCar { .. }) => ("half-car", 2),
        Some(Layout::FullCar { .. }) => ("full-car", 4),
        None => ("", 1),
    };
    if index >= count {
        let rule = match count {
            _ if layout.is_none() => {
                "a rig without a [model] table has no harvesters to tell apart: leave it out".into()
            }
            1 => format!("a {layout_name} rig has one harvester, index 0"),
            n => format!("a {layout_name} rig has {n} harvesters, 0..={}", n - 1),
        };
        return Err(RigError::Invalid {
            origin: origin.clone(),
            key: table.dotted("harvester"),
            value: index as f64,
            rule,
        });
    }
    Ok(index as usize)
}

/// `source`: when the rig declares sources, one of their names.
fn source(table: &mut Reader<'_>, sources: &[SourceSpec]) -> Result<Option<String>, RigError> {
    let Some((name, origin)) = table.word("source")? else {
        return Ok(None);
    };
    let names: Vec<&str> = sources.iter().map(|s| s.name.as_str()).collect();
    if names.is_empty() || names.contains(&name) {
        return Ok(Some(name.to_string()));
    }
    Err(RigError::UnknownSource {
        origin: origin.clone(),
        key: table.dotted("source"),
        value: name.to_string(),
        names: names.iter().map(|n| n.to_string()).collect(),
    })
}

fn read_mapping(table: &mut Reader<'_>) -> Result<ChannelMapping, RigError> {
    let wav_channel = table.integer("wav_channel", "a WAV channel index", 0..=MAX_EXACT_INTEGER)?;
    Ok(ChannelMapping {
        field: table.field("field")?,
        wav_channel: wav_channel.map(|(index, _)| index as usize),
        full_scale: table.number("full_scale", FULL_SCALE)?.map(|n| n.value),
        dbc_signal: dbc_signal(table)?,
        can: match table.table("can", CAN_SIGNAL)? {
            Some(can) => Some(read_can(can)?),
            None => None,
        },
    })
}

/// `dbc_signal = "Message.Signal"`: exactly one dot, both parts non-empty.
fn dbc_signal(table: &mut Reader<'_>) -> Result<Option<String>, RigError> {
    let Some((text, origin)) = table.string("dbc_signal")? else {
        return Ok(None);
    };
    let well_formed = text.split_once('.').is_some_and(|(message, signal)| {
        !message.is_empty() && !signal.is_empty() && !signal.contains('.')
    });
    if well_formed {
        return Ok(Some(text.to_string()));
    }
    Err(RigError::WrongType {
        origin: origin.clone(),
        key: table.dotted("dbc_signal"),
        expected: "a string of the form \"Message.Signal\"",
        found: format!("string {text:?}"),
    })
}

fn read_can(mut can: Reader<'_>) -> Result<CanSignal, RigError> {
    let (id, extended) = frame_id(&mut can)?;
    let start_bit = can.integer("start_bit", "a start bit", 0..=PAYLOAD_BITS - 1)?;
    let start_bit = start_bit.ok_or_else(|| can.missing("start_bit", None))?.0;
    let length = can.integer("length", "a signal length in bits", 1..=64)?;
    let (length, length_origin) = length.ok_or_else(|| can.missing("length", None))?;
    let byte_order = can.choice("byte_order", BYTE_ORDER_NAMES, BYTE_ORDERS)?;
    if let Some(rule) = past_payload(start_bit, length, byte_order, "") {
        return Err(RigError::Invalid {
            origin: length_origin.clone(),
            key: can.dotted("length"),
            value: length as f64,
            rule,
        });
    }
    let signed = can.boolean("signed")?.unwrap_or(false);
    let mux = multiplex(&mut can, byte_order)?;
    can.finish()?;
    Ok(CanSignal {
        id,
        extended,
        start_bit: start_bit as u16,
        length: length as u16,
        byte_order,
        signed,
        mux,
    })
}

/// `id` and `extended` (default: the id needs 29 bits).
fn frame_id(can: &mut Reader<'_>) -> Result<(u32, bool), RigError> {
    let id = can.integer("id", "a CAN id", 0..=MAX_EXACT_INTEGER)?;
    let (id, origin) = id.ok_or_else(|| can.missing("id", None))?;
    let extended = can.boolean("extended")?.unwrap_or(id > MAX_STANDARD_ID);
    let rule = if id > MAX_EXTENDED_ID {
        format!("{id:#X} is too large for an extended (29-bit) frame, max 0x1FFFFFFF")
    } else if !extended && id > MAX_STANDARD_ID {
        format!("{id:#X} is too large for a standard (11-bit) frame (extended = false), max 0x7FF")
    } else {
        return Ok((id as u32, extended));
    };
    Err(RigError::Invalid {
        origin: origin.clone(),
        key: can.dotted("id"),
        value: id as f64,
        rule,
    })
}

/// Why a signal of `length` bits from `start_bit` does not fit the payload
/// (None: it fits). `prefix` is "" or "mux_" for the key names.
fn past_payload(start_bit: u64, length: u64, order: ByteOrder, prefix: &str) -> Option<String> {
    match order {
        ByteOrder::LittleEndian => {
            let end = start_bit + length;
            (end > PAYLOAD_BITS).then(|| {
                format!(
                    "{prefix}start_bit {start_bit} + {prefix}length {length} = {end} bits, \
                     past the 512-bit (64-byte) CAN FD payload"
                )
            })
        }
        ByteOrder::BigEndian => {
            let lsb_byte = motorola_lsb(start_bit, length) / 8;
            (lsb_byte >= PAYLOAD_BITS / 8).then(|| {
                format!(
                    "a big-endian signal from {prefix}start_bit {start_bit} (its MSB) with \
                     {prefix}length {length} ends in byte {lsb_byte}, past the 64-byte CAN FD payload"
                )
            })
        }
    }
}

/// The LSB of a big-endian signal as a position counted MSB-first through
/// the payload (byte 0 bit 7 is 0, byte 0 bit 0 is 7, byte 1 bit 7 is 8):
/// in that order a Motorola signal's bits are consecutive.
fn motorola_lsb(start_bit: u64, length: u64) -> u64 {
    let msb = 8 * (start_bit / 8) + 7 - start_bit % 8;
    msb + length - 1
}

/// `mux_start_bit`, `mux_length`, `mux_value`: all three or none.
fn multiplex(can: &mut Reader<'_>, order: ByteOrder) -> Result<Option<Multiplex>, RigError> {
    let start = can.integer(MUX[0], "a start bit", 0..=PAYLOAD_BITS - 1)?;
    let length = can.integer(MUX[1], "a signal length in bits", 1..=64)?;
    let value = can.integer(MUX[2], "a multiplexor value", 0..=MAX_EXACT_INTEGER)?;
    let given = [start, length, value];
    let (Some(start), Some(length), Some(value)) = (start, length, value) else {
        return match given.iter().position(Option::is_some) {
            None => Ok(None),
            Some(present) => {
                let missing = given.iter().position(Option::is_none).expect("not all");
                Err(RigError::Requires {
                    origin: given[present].expect("present").1.clone(),
                    key: can.dotted(MUX[present]),
                    needs: can.dotted(MUX[missing]),
                    rule: "give mux_start_bit, mux_length and mux_value together, or none",
                })
            }
        };
    };
    let rule = past_payload(start.0, length.0, order, "mux_").or_else(|| {
        let max = u64::MAX >> (64 - length.0);
        (value.0 > max).then(|| format!("it must fit in mux_length = {} bits, max {max}", length.0))
    });
    if let Some(rule) = rule {
        return Err(RigError::Invalid {
            origin: value.1.clone(),
            key: can.dotted(MUX[2]),
            value: value.0 as f64,
            rule,
        });
    }
    Ok(Some(Multiplex {
        start_bit: start.0 as u16,
        length: length.0 as u16,
        value: value.0,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motorola_signals_run_down_then_on_to_the_next_byte() {
        // A 16-bit big-endian signal with its MSB at byte 0 bit 7 ends at
        // byte 1 bit 0 (position 15).
        assert_eq!(motorola_lsb(7, 16), 15);
        // MSB at byte 0 bit 0, two bits: the LSB is byte 1 bit 7.
        assert_eq!(motorola_lsb(0, 2), 8);
        // The last byte's bits: MSB at bit 511 (byte 63 bit 7), 8 bits fit.
        assert_eq!(motorola_lsb(511, 8), 511);
        assert_eq!(past_payload(511, 8, ByteOrder::BigEndian, ""), None);
        assert!(past_payload(504, 2, ByteOrder::BigEndian, "").is_some());
        // Byte 0 bit 7 down through all 64 bytes.
        assert_eq!(past_payload(7, 64, ByteOrder::BigEndian, ""), None);
    }

    #[test]
    fn little_endian_signals_run_up_to_bit_511() {
        assert_eq!(past_payload(448, 64, ByteOrder::LittleEndian, ""), None);
        let rule = past_payload(449, 64, ByteOrder::LittleEndian, "mux_").unwrap();
        assert_eq!(
            rule,
            "mux_start_bit 449 + mux_length 64 = 513 bits, past the 512-bit (64-byte) CAN FD payload"
        );
    }
}
