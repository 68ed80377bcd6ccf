//! rigscope's own DBC reader: the bytes of a DBC file in, a [`Dbc`] model
//! out (messages, signals with their multiplexing resolved as cantools
//! resolves it, value tables, the attributes that matter for framing).
//!
//! It replaced the can-dbc crate, which truncated ids to 16 bits, refused
//! Windows-1252 and ignored extended multiplexing (`SG_MUL_VAL_`). The
//! semantics follow cantools' `database/can/formats/dbc.py`: a message id
//! with bit 31 set is extended (29 bits), else standard (11 bits), and any
//! other id is an error; `[0|0]` means no range; a signal whose message has
//! exactly one multiplexor (`M` or `mNM`) is switched by it, otherwise by
//! the switch its `SG_MUL_VAL_` names. Statements it has no use for (`CM_`,
//! `EV_`, `SIG_GROUP_`, relations, ...) are skipped to their `;`.
//!
//! Pure: takes bytes and a display name for messages, no I/O. Errors name
//! the file, the line and quote a short printable excerpt of it. Decoding
//! frames is not here (that is `decode`).

mod lex;
mod parse;

use std::collections::BTreeMap;

pub use lex::{Encoding, decode_text};

use crate::rig::ByteOrder;

/// Why a DBC text cannot be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DbcError {
    #[error("{file}:{line}:{column}: {what}: `{excerpt}`")]
    Syntax {
        file: String,
        line: u32,
        column: u32,
        what: String,
        excerpt: String,
    },
    #[error("{file}:{line}: message {message}: id {id} {reason}: `{excerpt}`")]
    BadId {
        file: String,
        line: u32,
        message: String,
        id: String,
        reason: &'static str,
        excerpt: String,
    },
}

impl DbcError {
    /// The line the error is on (1-based).
    pub fn line(&self) -> u32 {
        match self {
            DbcError::Syntax { line, .. } | DbcError::BadId { line, .. } => *line,
        }
    }

    /// The display name of the file.
    pub fn file(&self) -> &str {
        match self {
            DbcError::Syntax { file, .. } | DbcError::BadId { file, .. } => file,
        }
    }
}

/// A parsed DBC file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dbc {
    /// In file order (`VECTOR__INDEPENDENT_SIG_MSG` left out, as cantools does).
    pub messages: Vec<Message>,
    /// `BU_` node names.
    pub nodes: Vec<String>,
    /// `VAL_TABLE_ name value "label" ... ;`, in file order.
    pub value_tables: Vec<(String, Vec<(i64, String)>)>,
    /// `BA_DEF_` (with the `BA_DEF_DEF_` default), in file order.
    pub attribute_definitions: Vec<AttributeDefinition>,
    /// Network attributes (`BA_ "name" value;`).
    pub attributes: BTreeMap<String, AttrValue>,
    /// The encoding the bytes were read as.
    pub encoding: Option<Encoding>,
}

/// One `BO_`.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// The id without the extended flag: 11 bits, or 29 when `extended`.
    pub id: u32,
    pub extended: bool,
    /// The id as written (bit 31 = extended); other statements refer to it.
    pub dbc_id: u64,
    pub name: String,
    /// Payload bytes (the DLC as a length, up to 64 for CAN FD).
    pub size: u32,
    /// The sender node (`Vector__XXX` for none).
    pub transmitter: String,
    pub signals: Vec<Signal>,
    /// `BA_ "name" BO_ id value;`
    pub attributes: BTreeMap<String, AttrValue>,
    /// `SG_MUL_VAL_` of this message, in file order.
    pub extended_mux: Vec<ExtendedMux>,
    /// Line of the `BO_`.
    pub line: u32,
}

/// How the raw bits of a signal are a number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueType {
    Integer,
    /// `SIG_VALTYPE_ ... : 1`.
    Float32,
    /// `SIG_VALTYPE_ ... : 2`.
    Float64,
}

/// The multiplexer indicator of an `SG_` as written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MuxIndicator {
    None,
    /// `M`
    Multiplexor,
    /// `mN`
    Multiplexed(u64),
    /// `mNM`: multiplexed by value N, and itself a multiplexor.
    MultiplexedMultiplexor(u64),
}

impl MuxIndicator {
    /// `M` or `mNM`.
    pub fn is_multiplexor(self) -> bool {
        matches!(
            self,
            MuxIndicator::Multiplexor | MuxIndicator::MultiplexedMultiplexor(_)
        )
    }
}

/// One `SG_`, with its multiplexing resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    pub name: String,
    pub start_bit: u32,
    pub length: u32,
    pub byte_order: ByteOrder,
    pub signed: bool,
    pub value_type: ValueType,
    pub factor: f64,
    pub offset: f64,
    /// `None` when the file writes `[0|0]` (no range).
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// As written (empty for none).
    pub unit: String,
    pub mux: MuxIndicator,
    pub receivers: Vec<String>,
    /// `VAL_` labels (value, label), in file order; empty for none.
    pub choices: Vec<(i64, String)>,
    /// `BA_ "name" SG_ id signal value;`
    pub attributes: BTreeMap<String, AttrValue>,
    /// The multiplexor that switches this signal (cantools'
    /// `multiplexer_signal`), `None` for a signal always present.
    pub multiplexer: Option<String>,
    /// The switch values it is present for, as inclusive ranges (cantools'
    /// `multiplexer_ids`); empty when `multiplexer` is `None`.
    pub multiplexer_ids: Vec<(u64, u64)>,
    /// Line of the `SG_`.
    pub line: u32,
}

/// One `SG_MUL_VAL_ id signal switch lo-hi, ...;`.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtendedMux {
    pub signal: String,
    pub switch: String,
    pub ranges: Vec<(u64, u64)>,
    pub line: u32,
}

/// What an attribute applies to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttrObject {
    Network,
    Node,
    Message,
    Signal,
    EnvVar,
}

/// An attribute value as written: a number or a string.
#[derive(Clone, Debug, PartialEq)]
pub enum AttrValue {
    Number(f64),
    Text(String),
}

/// One `BA_DEF_`.
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeDefinition {
    pub name: String,
    pub object: AttrObject,
    /// `INT`, `HEX`, `FLOAT`, `STRING` or `ENUM`.
    pub type_name: String,
    /// The `ENUM` choices.
    pub choices: Vec<String>,
    /// `BA_DEF_DEF_`.
    pub default: Option<AttrValue>,
}

/// cantools' VFrameFormat choices, used when a file declares it as `INT`.
const VFRAMEFORMAT: [&str; 16] = [
    "StandardCAN",
    "ExtendedCAN",
    "reserved",
    "J1939PG",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "reserved",
    "StandardCAN_FD",
    "ExtendedCAN_FD",
];

impl Dbc {
    /// Parses the bytes of a DBC file; `file` names it in errors.
    pub fn parse(bytes: &[u8], file: &str) -> Result<Dbc, DbcError> {
        let (text, encoding) = decode_text(bytes);
        let mut dbc = parse::parse(&text, file)?;
        dbc.encoding = Some(encoding);
        Ok(dbc)
    }

    /// The message called `name` (the last one, as cantools' name lookup).
    pub fn message(&self, name: &str) -> Option<&Message> {
        self.messages.iter().rev().find(|m| m.name == name)
    }

    pub fn attribute_definition(&self, name: &str) -> Option<&AttributeDefinition> {
        self.attribute_definitions.iter().find(|d| d.name == name)
    }

    /// The network's `ProtocolType` (its `BA_`, else the `BA_DEF_DEF_`).
    pub fn protocol_type(&self) -> Option<&str> {
        let v = self
            .attributes
            .get("ProtocolType")
            .or(self.attribute_definition("ProtocolType")?.default.as_ref());
        match v? {
            AttrValue::Text(s) => Some(s),
            AttrValue::Number(_) => None,
        }
    }

    /// A message's `VFrameFormat` as cantools resolves it (the message's
    /// attribute, else the default; an index into the ENUM choices).
    pub fn frame_format(&self, message: &Message) -> Option<String> {
        let def = self.attribute_definition("VFrameFormat")?;
        let choices: Vec<&str> = if def.type_name == "ENUM" {
            def.choices.iter().map(String::as_str).collect()
        } else {
            VFRAMEFORMAT.to_vec()
        };
        let pick = |v: &AttrValue| match v {
            AttrValue::Text(s) if def.type_name == "ENUM" => Some(s.clone()),
            AttrValue::Text(s) => {
                let i: usize = s.trim().parse().ok()?;
                choices.get(i).map(|c| c.to_string())
            }
            AttrValue::Number(n) => {
                let i = usize::try_from(*n as i64).ok()?;
                choices.get(i).map(|c| c.to_string())
            }
        };
        match message.attributes.get("VFrameFormat") {
            Some(v) => pick(v),
            None => pick(def.default.as_ref()?),
        }
    }

    /// J1939: an extended message whose VFrameFormat is `J1939PG`, or any
    /// extended message of a network whose `ProtocolType` is `J1939`.
    pub fn is_j1939(&self, message: &Message) -> bool {
        message.extended
            && (self.frame_format(message).as_deref() == Some("J1939PG")
                || self
                    .protocol_type()
                    .is_some_and(|p| p.eq_ignore_ascii_case("J1939")))
    }
}

impl Message {
    pub fn signal(&self, name: &str) -> Option<&Signal> {
        self.signals.iter().find(|s| s.name == name)
    }
}

#[cfg(test)]
mod tests;
